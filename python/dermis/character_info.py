"""Text description of a character file, for ``dermis info``."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def describe_character(
    path: str | os.PathLike[str],
    skeleton: str | os.PathLike[str] | None = None,
    weights: str | os.PathLike[str] | None = None,
) -> list[str]:
    """Describe a character file in a few lines of text.

    Parameters
    ----------
    path : str or os.PathLike
        Any file :func:`dermis.load_character` reads (a MakeHuman base mesh binds to the rig
        beside it); ``skeleton`` (``.mhskel``) and ``weights`` (``.mhw``) name a MakeHuman rig
        explicitly.

    Returns
    -------
    list of str
        Vertices, faces, joints, weights (K and per-vertex influence counts), the bounding box
        in metres, and the animation (frames, fps, duration).
    """
    from dermis import load_character

    p = Path(path)
    c = load_character(p, skeleton=skeleton, weights=weights)
    v = c.vertices
    lines = [
        f"character: {p.name} ({c.name})",
        f"vertices: {len(v)}",
        f"faces: {len(c.faces)} triangles",
        f"uvs: {'yes' if c.uvs is not None else 'no'}",
    ]
    sk = c.skeleton
    roots = [sk.names[j] for j in np.flatnonzero(sk.parents < 0)]
    lines.append(f"joints: {len(sk)}" + (f" (root: {', '.join(roots[:3])})" if roots else ""))
    w = c.weights
    if w is None:
        lines.append("weights: none")
    else:
        used = (w.values > 0).sum(axis=1)
        lines.append(f"weights: K={w.k}, influences per vertex {used.min()}..{used.max()} (mean {used.mean():.2f})")
    lo, hi = v.min(axis=0), v.max(axis=0)
    size = hi - lo
    lines.append(
        "bounding box: "
        f"[{lo[0]:.3f}, {lo[1]:.3f}, {lo[2]:.3f}] .. [{hi[0]:.3f}, {hi[1]:.3f}, {hi[2]:.3f}] m "
        f"(size {size[0]:.3f} x {size[1]:.3f} x {size[2]:.3f})"
    )
    a = c.animation
    if a is None:
        lines.append("animation: none")
    else:
        frames = a.num_frames
        lines.append(f"animation: '{c.animation_name}', {frames} frames at {a.fps:g} fps ({frames / a.fps:.3f} s)")
    return lines
