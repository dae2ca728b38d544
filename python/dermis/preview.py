"""Headless previews of posed meshes: shaded frames, colour maps, panels and video files.

Frames are rendered by the core's software rasteriser (``dermis._core.render``): no GPU, no
display, and the same input gives the same bytes on any machine and thread count.

Typical use::

    frames = render_frames(posed, faces, camera="follow")           # uint8 [F, H, W, 3]
    panel = side_by_side([lbs_frames, dqs_frames], ["LBS", "DQS"])
    save_mp4("compare.mp4", panel, fps=30)

Colours are RGB floats in ``[0, 1]``; images are ``uint8 [F, H, W, 3]``, top row first.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dermis import _core
from dermis._files import atomic_path

__all__ = [
    "render_frames",
    "iter_frames",
    "frame_cameras",
    "side_by_side",
    "add_label",
    "is_blank",
    "scalar_colors",
    "label_colors",
    "weight_colors",
    "dominant_bone_colors",
    "volume_change_colors",
    "distortion_colors",
    "save_png",
    "save_gif",
    "save_mp4",
    "SKIN",
]

#: Default surface colour: a neutral light clay.
SKIN = (0.86, 0.74, 0.64)
#: Default background: a pale blue-grey (the core's default).
BACKGROUND = tuple(round(c, 6) for c in _core.PREVIEW_BACKGROUND)


# --------------------------------------------------------------------------------------------
# Rendering


def _as_vertices(vertices: npt.ArrayLike) -> np.ndarray:
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    if v.ndim == 2:
        v = v[None]
    if v.ndim != 3 or v.shape[2] != 3 or v.shape[0] == 0:
        raise ValueError(f"vertices: expected [F, n, 3] or [n, 3], got shape {np.shape(vertices)}")
    return v


def _as_faces(faces: npt.ArrayLike, n: int) -> np.ndarray:
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces: expected [m, 3], got shape {f.shape}")
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces: expected integers, got {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= n):
        bad = np.argwhere((f < 0) | (f >= n))[0]
        raise ValueError(f"faces[{bad[0]}, {bad[1]}] = {f[tuple(bad)]} is out of range for {n} vertices")
    return np.ascontiguousarray(f, dtype=np.int32)


def _as_colors(colors: npt.ArrayLike | None, frames: int, n: int) -> np.ndarray:
    if colors is None:
        colors = SKIN
    c = np.asarray(colors)
    if np.issubdtype(c.dtype, np.integer):
        c = c / 255.0  # uint8 colours
    c = np.ascontiguousarray(c, dtype=np.float32)
    if c.shape == (3,):
        c = np.ascontiguousarray(np.broadcast_to(c, (n, 3)))
    if c.shape not in ((n, 3), (frames, n, 3)):
        raise ValueError(f"colors: expected [3], [n, 3] or [F, n, 3] with n={n}, F={frames}, got {c.shape}")
    return c


def frame_cameras(
    vertices: npt.ArrayLike,
    camera: str = "fixed",
    *,
    azimuth: float = 30.0,
    elevation: float = 15.0,
    fov: float = 40.0,
    aspect: float = 4 / 3,
) -> tuple[np.ndarray, np.ndarray]:
    """Eyes and targets of the preview camera, one per frame (framed by the core,
    ``dermis._core.frame_clip``).

    Parameters
    ----------
    vertices : array_like
        ``[F, n, 3]`` (or ``[n, 3]``) positions, metres, Y up.
    camera : {"fixed", "follow"}
        ``fixed`` frames the whole clip from one place; ``follow`` keeps the same distance and
        direction but aims at each frame's bounding-box centre (for motions that travel).
    azimuth, elevation : float
        View direction in degrees: azimuth around Y from +Z (the character's front) towards
        +X, elevation above the horizon.
    fov : float
        Vertical field of view, degrees.
    aspect : float
        Image width / height.

    Returns
    -------
    eyes, targets : numpy.ndarray
        ``[F, 3]`` float32 each.
    """
    v = _as_vertices(vertices)
    eyes, targets, _ = _core.frame_clip(v, camera, False, azimuth=azimuth, elevation=elevation, fov=fov, aspect=aspect)
    shape = (len(v), 3)
    return np.ascontiguousarray(np.broadcast_to(eyes, shape)), np.ascontiguousarray(np.broadcast_to(targets, shape))


def render_frames(
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    colors: npt.ArrayLike | None = None,
    *,
    scalars: npt.ArrayLike | None = None,
    colormap: str = "viridis",
    vmin: float | None = None,
    vmax: float | None = None,
    camera: str | tuple[npt.ArrayLike, npt.ArrayLike] = "fixed",
    width: int = 640,
    height: int = 480,
    fov: float = 40.0,
    azimuth: float = 30.0,
    elevation: float = 15.0,
    floor: bool | float = True,
    shadow: float | None = None,
    background: Sequence[float] = BACKGROUND,
    cull_backfaces: bool = True,
) -> np.ndarray:
    """Render a mesh, still or animated, to RGB8 frames.

    Parameters
    ----------
    vertices : array_like
        ``[F, n, 3]`` or ``[n, 3]`` positions (float32 is used without a copy).
    faces : array_like
        ``[m, 3]`` vertex indices, counter-clockwise seen from outside.
    colors : array_like, optional
        ``[3]`` one colour, ``[n, 3]`` per vertex or ``[F, n, 3]`` per vertex and frame; floats
        in ``[0, 1]`` or uint8. Default :data:`SKIN`. Ignored when ``scalars`` is given.
    scalars : array_like, optional
        ``[n]`` or ``[F, n]`` values painted through ``colormap``; one range for all frames.
    colormap : str
        ``viridis``, ``turbo``, ``coolwarm`` or ``gray``.
    vmin, vmax : float, optional
        Values at the ends of the map (default: the finite min and max over all frames).
    camera : {"fixed", "follow"} or (eyes, targets)
        See :func:`frame_cameras`; or explicit ``[3]``/``[F, 3]`` eyes and targets.
    width, height : int
        Image size, pixels.
    fov, azimuth, elevation : float
        Camera field of view and direction, degrees.
    floor : bool or float
        ``True``: a checker floor under the lowest vertex of the clip; a float: the floor's
        height; ``False``: none. Its extent, checker size and contact shadow are the core's
        (``dermis._core.frame_clip``).
    shadow : float, optional
        Darkness of the contact shadow on the floor, ``[0, 1]`` (default the core's, 0.45).
    background : sequence of 3 floats
    cull_backfaces : bool
        Leave on for closed meshes; turn off for open ones (clothing, single-sided planes).

    Returns
    -------
    numpy.ndarray
        ``[F, height, width, 3]`` uint8.
    """
    parts = list(
        iter_frames(
            vertices, faces, colors, batch=1 << 30, scalars=scalars, colormap=colormap, vmin=vmin, vmax=vmax,
            camera=camera, width=width, height=height, fov=fov, azimuth=azimuth, elevation=elevation,
            floor=floor, shadow=shadow, background=background, cull_backfaces=cull_backfaces,
        )
    )
    return parts[0]  # one batch: all frames in one call


def iter_frames(
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    colors: npt.ArrayLike | None = None,
    *,
    batch: int = 32,
    scalars: npt.ArrayLike | None = None,
    colormap: str = "viridis",
    vmin: float | None = None,
    vmax: float | None = None,
    camera: str | tuple[npt.ArrayLike, npt.ArrayLike] = "fixed",
    width: int = 640,
    height: int = 480,
    fov: float = 40.0,
    azimuth: float = 30.0,
    elevation: float = 15.0,
    floor: bool | float = True,
    shadow: float | None = None,
    background: Sequence[float] = BACKGROUND,
    cull_backfaces: bool = True,
) -> Iterator[np.ndarray]:
    """Like :func:`render_frames`, but yields the frames ``batch`` at a time
    (``uint8 [<=batch, H, W, 3]`` each), so that long clips never sit in memory whole. The
    camera, floor and colour range are those of the whole clip. Pass the iterator straight to
    :func:`save_mp4` or :func:`save_gif`."""
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    v = _as_vertices(vertices)
    frames, n = v.shape[:2]
    f = _as_faces(faces, n)
    if not np.isfinite(v).all():
        bad = np.argwhere(~np.isfinite(v))[0]
        raise ValueError(f"vertices[{bad[0]}, {bad[1]}] is not finite")
    if scalars is not None:
        colors = scalar_colors(scalars, colormap, vmin=vmin, vmax=vmax)
    c = _as_colors(colors, frames, n)
    # The camera and floor of the whole clip, from the core (one pass over the vertices).
    framing = camera if isinstance(camera, str) else None
    eyes, targets, floor_spec = _core.frame_clip(
        v, framing, floor is not False, None if isinstance(floor, bool) else float(floor),
        azimuth=azimuth, elevation=elevation, fov=fov, aspect=width / height, shadow=shadow,
    )
    if framing is None:
        eyes = np.ascontiguousarray(np.reshape(camera[0], (-1, 3)), np.float32)
        targets = np.ascontiguousarray(np.reshape(camera[1], (-1, 3)), np.float32)
    if len(eyes) not in (1, frames) or len(targets) != len(eyes):
        raise ValueError(f"camera: {len(eyes)} eyes and {len(targets)} targets for {frames} frames (need 1 or {frames} of each)")
    options = dict(
        width=int(width),
        height=int(height),
        fov_y=float(fov),
        background=tuple(float(x) for x in background),
        floor=floor_spec,
        cull_backfaces=bool(cull_backfaces),
    )
    for start in range(0, frames, batch):
        part = slice(start, min(start + batch, frames))
        yield _core.render(
            v[part],
            f,
            c[part] if c.ndim == 3 else c,
            eyes[part] if len(eyes) > 1 else eyes,
            targets[part] if len(targets) > 1 else targets,
            **options,
        )


def is_blank(frame: npt.ArrayLike) -> bool:
    """True when every pixel of ``frame [..., H, W, 3]`` has the same colour."""
    a = np.asarray(frame)
    return bool(a.size == 0 or (a.reshape(-1, a.shape[-1]) == a.reshape(-1, a.shape[-1])[0]).all())


# --------------------------------------------------------------------------------------------
# Colour maps


def scalar_colors(
    values: npt.ArrayLike,
    colormap: str = "viridis",
    *,
    vmin: float | None = None,
    vmax: float | None = None,
    symmetric: bool = False,
    percentile: float | None = None,
) -> np.ndarray:
    """Per-vertex values to colours.

    Parameters
    ----------
    values : array_like
        ``[n]`` or ``[F, n]``; NaN marks "no value" (painted grey).
    colormap : str
        ``viridis``, ``turbo``, ``coolwarm`` or ``gray``.
    vmin, vmax : float, optional
        Values at the ends of the map; default the finite min and max over everything.
    symmetric : bool
        Centre the range on 0: ``[-m, m]`` with ``m`` the largest magnitude (for signed values).
    percentile : float, optional
        Robust range: take ``m`` (or vmin/vmax) from the ``percentile``-th percentile of the
        magnitudes instead of the extremes, so that a few outliers do not wash out the map.

    Returns
    -------
    numpy.ndarray
        ``[n, 3]`` or ``[F, n, 3]`` float32.
    """
    a = np.asarray(values, dtype=np.float32)
    if a.ndim not in (1, 2):
        raise ValueError(f"values: expected [n] or [F, n], got shape {a.shape}")
    finite = a[np.isfinite(a)]
    if symmetric:
        mags = np.abs(finite)
        m = float(np.percentile(mags, percentile) if percentile is not None else mags.max()) if mags.size else 0.0
        vmin = -m if vmin is None else vmin
        vmax = m if vmax is None else vmax
    elif percentile is not None and finite.size:
        vmin = float(np.percentile(finite, 100 - percentile)) if vmin is None else vmin
        vmax = float(np.percentile(finite, percentile)) if vmax is None else vmax
    if finite.size:
        vmin = float(finite.min()) if vmin is None else float(vmin)
        vmax = float(finite.max()) if vmax is None else float(vmax)
    flat = np.ascontiguousarray(a.reshape(-1))
    out = _core.colormap(flat, colormap, vmin, vmax)
    return out.reshape(a.shape + (3,))


def label_colors(labels: npt.ArrayLike) -> np.ndarray:
    """Distinct, stable colours ``[n, 3]`` for integer labels ``[n]`` (>= 0)."""
    lab = np.asarray(labels)
    if lab.ndim != 1 or (lab.size and not np.issubdtype(lab.dtype, np.integer)):
        raise ValueError(f"labels: expected [n] integers, got shape {lab.shape}, dtype {lab.dtype}")
    return _core.categorical_colors(np.ascontiguousarray(lab, dtype=np.int32))


def _weight_arrays(weights: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(indices [n, K], values [n, K])`` from a :class:`dermis.Weights`, a pair, or a dense
    ``[n, J]`` matrix."""
    if hasattr(weights, "indices") and hasattr(weights, "values"):
        return np.asarray(weights.indices), np.asarray(weights.values, dtype=np.float32)
    if isinstance(weights, tuple) and len(weights) == 2:
        return np.asarray(weights[0]), np.asarray(weights[1], dtype=np.float32)
    dense = np.asarray(weights, dtype=np.float32)
    if dense.ndim != 2:
        raise ValueError(f"weights: expected dermis.Weights, (indices, values) or dense [n, J], got shape {dense.shape}")
    n, j = dense.shape
    return np.broadcast_to(np.arange(j, dtype=np.int32), (n, j)), dense


def weight_colors(weights: Any, joint: int, colormap: str = "viridis") -> np.ndarray:
    """Colours ``[n, 3]`` showing how much joint ``joint`` moves each vertex (0 → 1).

    ``weights`` is a :class:`dermis.Weights`, an ``(indices [n, K], values [n, K])`` pair or a
    dense ``[n, J]`` matrix.
    """
    idx, val = _weight_arrays(weights)
    w = np.where(idx == joint, val, 0.0).sum(axis=1)
    return scalar_colors(w, colormap, vmin=0.0, vmax=1.0)


def dominant_bone_colors(weights: Any) -> np.ndarray:
    """Colours ``[n, 3]``: each vertex painted with the palette colour of its heaviest joint."""
    idx, val = _weight_arrays(weights)
    dominant = np.take_along_axis(idx, np.argmax(val, axis=1)[:, None], axis=1)[:, 0]
    return label_colors(dominant)


def volume_change_colors(change: npt.ArrayLike, limit: float | None = None) -> np.ndarray:
    """Colours for a signed local volume change (``[n]`` or ``[F, n]``, 0 = unchanged):
    blue where the surface shrinks, red where it grows, on a range ``±limit`` (default the 98th
    percentile of the magnitudes)."""
    if limit is not None:
        return scalar_colors(change, "coolwarm", vmin=-abs(limit), vmax=abs(limit))
    return scalar_colors(change, "coolwarm", symmetric=True, percentile=98.0)


def distortion_colors(distortion: npt.ArrayLike, vmax: float | None = None) -> np.ndarray:
    """Colours for a non-negative distortion (edge-length change, ``[n]`` or ``[F, n]``) from 0
    to ``vmax`` (default the 98th percentile), through ``turbo``."""
    d = np.asarray(distortion, dtype=np.float32)
    if vmax is None:
        finite = d[np.isfinite(d)]
        vmax = float(np.percentile(finite, 98.0)) if finite.size else 1.0
    return scalar_colors(d, "turbo", vmin=0.0, vmax=max(vmax, 1e-12))


# --------------------------------------------------------------------------------------------
# Panels and labels


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)  # the font Pillow ships; no system fonts
    except TypeError:  # Pillow < 10.1 has only the fixed bitmap font
        return ImageFont.load_default()


def add_label(frames: npt.ArrayLike, text: str, *, size: int = 16) -> np.ndarray:
    """``frames [F, H, W, 3]`` (or ``[H, W, 3]``) with ``text`` written in the top-left corner,
    dark on a light box. Returns a new array of the same shape."""
    from PIL import Image, ImageDraw

    a = np.asarray(frames, dtype=np.uint8)
    single = a.ndim == 3
    stack = a[None] if single else a
    if stack.ndim != 4 or stack.shape[-1] != 3:
        raise ValueError(f"frames: expected [F, H, W, 3] or [H, W, 3], got shape {a.shape}")
    font = _font(size)
    # Draw the label once on a transparent strip, then blend it into every frame.
    probe = ImageDraw.Draw(Image.new("L", (1, 1)))
    left, top, right, bottom = probe.textbbox((0, 0), text, font=font)
    pad = max(2, size // 4)
    h, w = stack.shape[1:3]
    bw, bh = min(w, right - left + 2 * pad), min(h, bottom - top + 2 * pad)
    if not text or bw <= 0 or bh <= 0:
        return a.copy()
    mask = Image.new("L", (bw, bh), 0)
    ImageDraw.Draw(mask).text((pad - left, pad - top), text, fill=255, font=font)
    ink = np.asarray(mask, dtype=np.float32)[..., None] / 255.0
    out = stack.copy()
    region = out[:, :bh, :bw].astype(np.float32)
    region = region * 0.35 + 255 * 0.65  # light box
    region = region * (1 - ink) + 20 * ink
    out[:, :bh, :bw] = np.clip(region + 0.5, 0, 255).astype(np.uint8)
    return out[0] if single else out


def side_by_side(stacks: Sequence[npt.ArrayLike], labels: Sequence[str] | None = None, *, gap: int = 4) -> np.ndarray:
    """Panels of several renders next to each other, one video.

    Parameters
    ----------
    stacks : sequence of array_like
        Each ``[F, H, W_i, 3]`` uint8 (or ``[H, W_i, 3]``: one still, repeated); all with the
        same ``H`` and, when animated, the same ``F``.
    labels : sequence of str, optional
        One caption per panel, drawn in its top-left corner.
    gap : int
        White pixels between panels.

    Returns
    -------
    numpy.ndarray
        ``[F, H, sum(W_i) + gap * (k - 1), 3]`` uint8.
    """
    arrays = [np.asarray(s, dtype=np.uint8) for s in stacks]
    if not arrays:
        raise ValueError("side_by_side: no panels")
    arrays = [a[None] if a.ndim == 3 else a for a in arrays]
    for i, a in enumerate(arrays):
        if a.ndim != 4 or a.shape[-1] != 3:
            raise ValueError(f"panel {i}: expected [F, H, W, 3], got shape {a.shape}")
    counts = {a.shape[0] for a in arrays} - {1}
    if len(counts) > 1:
        raise ValueError(f"panels have different frame counts: {[a.shape[0] for a in arrays]}")
    if len({a.shape[1] for a in arrays}) > 1:
        raise ValueError(f"panels have different heights: {[a.shape[1] for a in arrays]}")
    if labels is not None:
        if len(labels) != len(arrays):
            raise ValueError(f"{len(labels)} labels for {len(arrays)} panels")
        arrays = [add_label(a, t) for a, t in zip(arrays, labels)]
    frames = counts.pop() if counts else 1
    h = arrays[0].shape[1]
    parts: list[np.ndarray] = []
    for i, a in enumerate(arrays):
        if i:
            parts.append(np.full((frames, h, gap, 3), 255, np.uint8))
        parts.append(np.broadcast_to(a, (frames,) + a.shape[1:]))
    return np.concatenate(parts, axis=2)


# --------------------------------------------------------------------------------------------
# Files (written to a temporary file beside the target, then renamed: never half-written)


def _frames_arg(frames: npt.ArrayLike) -> np.ndarray:
    a = np.asarray(frames)
    if a.dtype != np.uint8:
        raise ValueError(f"frames: expected uint8 images, got {a.dtype}")
    if a.ndim == 3:
        a = a[None]
    if a.ndim != 4 or a.shape[-1] != 3 or 0 in a.shape:
        raise ValueError(f"frames: expected [F, H, W, 3] with F, H, W > 0, got shape {a.shape}")
    return a


def _atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    with atomic_path(path) as tmp:
        write(tmp)
    return Path(path)


def save_png(path: str | os.PathLike, frame: npt.ArrayLike) -> Path:
    """Write one image ``[H, W, 3]`` (or a single-frame ``[1, H, W, 3]``) as PNG."""
    import imageio.v3 as iio

    a = _frames_arg(frame)
    if a.shape[0] != 1:
        raise ValueError(f"save_png: {a.shape[0]} frames given; pick one (frames[i]) or use save_gif/save_mp4")
    return _atomic_write(path, lambda tmp: iio.imwrite(tmp, a[0], extension=".png"))


def save_gif(path: str | os.PathLike, frames: npt.ArrayLike | Iterable[np.ndarray], fps: float = 25.0) -> Path:
    """Write frames ``[F, H, W, 3]`` (or an iterable of such stacks, e.g. :func:`iter_frames`)
    as a looping GIF at ``fps`` frames per second (GIF stores
    delays in hundredths of a second, so 25 or 50 fps play exactly)."""
    import imageio.v3 as iio

    a = _frames_arg(frames if isinstance(frames, np.ndarray) else np.concatenate([_frames_arg(c) for c in frames]))
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    duration = 1000.0 / fps
    return _atomic_write(path, lambda tmp: iio.imwrite(tmp, a, extension=".gif", duration=duration, loop=0))


def save_mp4(
    path: str | os.PathLike, frames: npt.ArrayLike | Iterable[np.ndarray], fps: float = 30.0, quality: float = 8.0
) -> Path:
    """Write frames ``[F, H, W, 3]`` as H.264 MP4 (yuv420p, playable everywhere), with the
    ffmpeg that ships inside the ``imageio-ffmpeg`` wheel. ``frames`` may also be an iterable
    of ``[k, H, W, 3]``/``[H, W, 3]`` arrays (e.g. :func:`iter_frames`), streamed to the encoder.
    Odd sizes are padded by one pixel (H.264 needs even sides). ``quality`` runs from 0
    (smallest) to 10 (best)."""
    import imageio_ffmpeg

    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    chunks = iter([frames]) if isinstance(frames, np.ndarray) else iter(frames)
    first = _frames_arg(next(chunks, np.zeros((0, 0, 0, 3), np.uint8)))
    h, w = first.shape[1] + first.shape[1] % 2, first.shape[2] + first.shape[2] % 2

    def even(a: np.ndarray) -> np.ndarray:
        if a.shape[1:3] != first.shape[1:3]:
            raise ValueError(f"frames: size {a.shape[1:3]} differs from the first frame's {first.shape[1:3]}")
        pad = ((0, 0), (0, h - a.shape[1]), (0, w - a.shape[2]), (0, 0))
        return np.pad(a, pad, mode="edge") if (h, w) != a.shape[1:3] else a

    def write(tmp: str) -> None:
        writer = imageio_ffmpeg.write_frames(
            tmp, (w, h), fps=fps, codec="libx264", quality=quality, macro_block_size=1, ffmpeg_log_level="error"
        )
        writer.send(None)  # start ffmpeg
        try:
            for chunk in _chain(first, chunks):
                for frame in even(chunk):
                    writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()

    return _atomic_write(path, write)


def _chain(first: np.ndarray, rest: Iterator[Any]) -> Iterator[np.ndarray]:
    yield first
    for chunk in rest:
        yield _frames_arg(chunk)
