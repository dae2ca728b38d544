"""Previews: the rendered object is where an independent pinhole model says, poses and colour
maps change the image as they should, files are written atomically and read back."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from dermis import Weights, preview

BG = np.array([round(c * 255) for c in preview.BACKGROUND], np.uint8)


def sphere(center=(0.0, 0.0, 0.0), r=1.0, rings=24, segments=48):
    """UV sphere: ``[(rings+1)(segments+1), 3]`` vertices, outward counter-clockwise faces."""
    th = np.linspace(0, np.pi, rings + 1)[:, None]
    ph = np.linspace(0, 2 * np.pi, segments + 1)[None, :]
    v = np.stack([np.sin(th) * np.cos(ph), np.cos(th) + 0 * ph, -np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    row = segments + 1
    a = (np.arange(rings)[:, None] * row + np.arange(segments)[None, :]).ravel()
    faces = np.concatenate([np.stack([a, a + row, a + 1], 1), np.stack([a + 1, a + row, a + row + 1], 1)])
    return (v * r + np.asarray(center)).astype(np.float32), faces.astype(np.int32)


def cylinder(height=2.0, r=0.25, rings=40, segments=32):
    """Closed-side cylinder along +Y from y=0 (an arm-like tube), ``[(rings+1)*segments, 3]``."""
    y = np.linspace(0, height, rings + 1)[:, None]
    ph = np.linspace(0, 2 * np.pi, segments, endpoint=False)[None, :]
    v = np.stack([r * np.cos(ph) + 0 * y, y + 0 * ph, -r * np.sin(ph) + 0 * y], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a, b = (i * segments + j).ravel(), (i * segments + (j + 1) % segments).ravel()
    faces = np.concatenate([np.stack([a, b, a + segments], 1), np.stack([b, b + segments, a + segments], 1)])
    return v.astype(np.float32), faces.astype(np.int32)


def bend(v, angle_deg, pivot_y=1.0):
    """Rotate the part above ``pivot_y`` about the Z axis through (0, pivot_y, 0): an elbow."""
    t = np.radians(angle_deg)
    rot = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]], np.float32)
    out = v.copy()
    up = v[:, 1] > pivot_y
    out[up] = (v[up] - [0, pivot_y, 0]) @ rot.T + [0, pivot_y, 0]
    return out


def mask(frame):
    """Pixels that are not background, ``[H, W]`` bool."""
    return (frame != BG).any(axis=-1)


def project(point, eye, target, fov_deg, width, height):
    """Independent pinhole model: pixel (x, y) of a world point for a Y-up look-at camera."""
    eye, target, point = (np.asarray(a, float) for a in (eye, target, point))
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0, 1, 0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    d = point - eye
    z = d @ fwd
    focal = (height / 2) / np.tan(np.radians(fov_deg) / 2)
    return width / 2 + focal * (d @ right) / z, height / 2 - focal * (d @ up) / z


def test_sphere_is_where_the_camera_says():
    centre, r = (0.6, 1.3, -0.4), 0.2
    v, f = sphere(centre, r)
    eye, target = (0.5, 1.8, 4.0), (0.0, 1.0, 0.0)
    frames = preview.render_frames(v, f, camera=(eye, target), width=320, height=240, fov=40, floor=False)
    assert frames.shape == (1, 240, 320, 3) and frames.dtype == np.uint8
    m = mask(frames[0])
    assert not preview.is_blank(frames[0])
    ys, xs = np.nonzero(m)
    px, py = project(centre, eye, target, 40, 320, 240)
    assert abs(xs.mean() + 0.5 - px) < 1.0 and abs(ys.mean() + 0.5 - py) < 1.0, (xs.mean(), ys.mean(), px, py)
    # Its area matches the projected disc (the sphere subtends asin(r/d)).
    dist = np.linalg.norm(np.subtract(centre, eye))
    focal = 120 / np.tan(np.radians(20))
    radius_px = focal * np.tan(np.arcsin(r / dist))
    assert m.sum() == pytest.approx(np.pi * radius_px**2, rel=0.06)


def test_default_camera_frames_the_object_and_floor_is_below():
    v, f = sphere((0.0, 1.0, 0.0), 1.0)
    frames = preview.render_frames(v, f, width=160, height=120, floor=False)
    ys, xs = np.nonzero(mask(frames[0]))
    assert abs(xs.mean() - 80) < 3 and abs(ys.mean() - 60) < 3
    # Nothing touches the border: the object is fully in view.
    assert xs.min() > 0 and xs.max() < 159 and ys.min() > 0 and ys.max() < 119
    with_floor = preview.render_frames(v, f, width=160, height=120)
    assert mask(with_floor[0])[-5:].all(), "the floor fills the bottom rows"
    assert not mask(with_floor[0])[:3].any(), "the sky stays background"


def test_two_poses_give_different_images_and_same_pose_same_bytes():
    v, f = cylinder()
    straight = preview.render_frames(v, f, width=160, height=120, camera=((0, 1, 6), (0, 1, 0)), azimuth=0)
    bent = preview.render_frames(bend(v, 70), f, width=160, height=120, camera=((0, 1, 6), (0, 1, 0)))
    assert (straight != bent).any(axis=-1).sum() > 500
    again = preview.render_frames(v, f, width=160, height=120, camera=((0, 1, 6), (0, 1, 0)))
    np.testing.assert_array_equal(straight, again)


def test_animation_fixed_and_follow_cameras():
    v, f = sphere((0, 1, 0), 0.5, 12, 24)
    clip = np.stack([v + np.float32([0.3 * k, 0, 0]) for k in range(4)])  # travels along +X
    fixed = preview.render_frames(clip, f, width=96, height=72, floor=False, azimuth=0, elevation=0)
    follow = preview.render_frames(clip, f, width=96, height=72, floor=False, camera="follow", azimuth=0, elevation=0)
    assert fixed.shape == follow.shape == (4, 72, 96, 3)
    cx_fixed = [np.nonzero(mask(fr))[1].mean() for fr in fixed]
    cx_follow = [np.nonzero(mask(fr))[1].mean() for fr in follow]
    assert np.all(np.diff(cx_fixed) > 2), f"fixed camera: the ball moves right {cx_fixed}"
    assert np.ptp(cx_follow) < 1.0, f"follow camera: the ball stays centred {cx_follow}"
    eyes, targets = preview.frame_cameras(clip, "follow")
    np.testing.assert_allclose(targets[:, 0], 0.3 * np.arange(4), atol=1e-5)
    np.testing.assert_allclose(eyes - targets, np.broadcast_to(eyes[0] - targets[0], eyes.shape), atol=1e-4)


def test_scalar_colours_paint_the_surface():
    v, f = sphere((0, 0, 0), 1.0)
    frames = preview.render_frames(v, f, scalars=v[:, 1], colormap="viridis", width=120, height=120, floor=False, elevation=0)
    m = mask(frames[0])
    ys, xs = np.nonzero(m)
    top = frames[0, ys.min() + 4, int(np.median(xs[ys == ys.min() + 4]))].astype(int)
    bottom = frames[0, ys.max() - 4, int(np.median(xs[ys == ys.max() - 4]))].astype(int)
    assert top[1] > top[2] and top[0] > 60, f"top is yellow-green {top}"
    assert bottom[2] > bottom[1], f"bottom is violet {bottom}"
    # Per-frame scalars share one range: a constant field of 0.5 over [0, 1] is mid-viridis.
    c = preview.scalar_colors(np.array([[0.0, 0.5], [1.0, 0.5]]))
    np.testing.assert_allclose(c[0, 1], c[1, 1])
    np.testing.assert_allclose(c[0, 0], np.float32([0x44, 0x01, 0x54]) / 255, atol=1e-6)


@pytest.mark.parametrize("name,tol", [("viridis", 0.015), ("turbo", 0.02), ("coolwarm", 0.015)])
def test_colormaps_match_matplotlib(name, tol):
    cm = pytest.importorskip("matplotlib").colormaps[name]
    t = np.linspace(0, 1, 101, dtype=np.float32)
    ours = preview.scalar_colors(t, name, vmin=0, vmax=1)
    theirs = cm(t)[:, :3]
    assert np.abs(ours - theirs).max() < tol


def test_colour_helpers():
    idx = np.array([[0, 2], [1, 0], [2, 1]], np.int32)
    val = np.array([[0.75, 0.25], [1.0, 0.0], [0.4, 0.6]], np.float32)
    w = Weights(idx, val)
    joint2 = preview.weight_colors(w, 2, "gray")
    np.testing.assert_allclose(joint2[:, 0], [0.25, 0.0, 0.4], atol=1e-6)
    dense = np.zeros((3, 3), np.float32)
    np.put_along_axis(dense, idx, val, axis=1)
    np.testing.assert_allclose(preview.weight_colors(dense, 2, "gray"), joint2)
    dom = preview.dominant_bone_colors(w)
    np.testing.assert_allclose(dom, preview.label_colors(np.array([0, 1, 1])))
    assert not np.allclose(dom[0], dom[1])
    vol = preview.volume_change_colors(np.array([-0.1, 0.0, 0.1, np.nan]))
    assert vol[0, 2] > vol[0, 0] and vol[2, 0] > vol[2, 2] and np.allclose(vol[1, 0], vol[1, 2], atol=0.02)
    np.testing.assert_allclose(vol[3], [0.55, 0.55, 0.55], atol=1e-6)  # no data: grey
    dist = preview.distortion_colors(np.array([0.0, 0.05, 0.1]), vmax=0.1)
    np.testing.assert_allclose(dist[2], preview.scalar_colors(np.array([1.0]), "turbo", vmin=0, vmax=1)[0])
    with pytest.raises(ValueError, match="negative"):
        preview.label_colors(np.array([0, -1]))
    with pytest.raises(ValueError, match="unknown colour map"):
        preview.scalar_colors(np.array([1.0]), "jet")


def test_side_by_side_and_labels():
    a = np.zeros((3, 40, 50, 3), np.uint8)
    b = np.full((3, 40, 30, 3), 100, np.uint8)
    still = np.full((40, 20, 3), 200, np.uint8)
    out = preview.side_by_side([a, b, still], ["LBS", "DQS", "ref"], gap=2)
    assert out.shape == (3, 40, 50 + 2 + 30 + 2 + 20, 3)
    assert (out[:, 30:, :50] == 0).all() and (out[:, 30:, 52:82] == 100).all() and (out[:, 30:, 84:] == 200).all()
    assert (out[:, :12, :20] != 0).any(), "the label is drawn"
    assert (out[:, :, 50:52] == 255).all()
    with pytest.raises(ValueError, match="frame counts"):
        preview.side_by_side([a, b[:2]])
    with pytest.raises(ValueError, match="heights"):
        preview.side_by_side([a, b[:, :30]])


def test_files_are_written_and_read_back(tmp_path: Path):
    v, f = cylinder()
    clip = np.stack([bend(v, a) for a in np.linspace(0, 90, 6)])
    frames = preview.render_frames(clip, f, width=96, height=64)
    assert all(not preview.is_blank(fr) for fr in frames)
    png = preview.save_png(tmp_path / "still.png", frames[3])
    np.testing.assert_array_equal(iio.imread(png), frames[3])  # PNG is lossless
    gif = preview.save_gif(tmp_path / "sub" / "clip.gif", frames, fps=25)
    back = iio.imread(gif)
    assert back.shape[:3] == (6, 64, 96)
    mp4 = preview.save_mp4(tmp_path / "clip.mp4", frames, fps=30)
    reader = iio2.get_reader(mp4, format="FFMPEG")
    assert reader.count_frames() == 6
    first = reader.get_data(0)
    assert first.shape == (64, 96, 3)
    assert np.abs(first.astype(int) - frames[0]).mean() < 8, "H.264 is lossy but close"
    # Streamed from an iterator of batches: the same frames as the one-shot render.
    batches = list(preview.iter_frames(clip, f, batch=4, width=96, height=64))
    assert [len(b) for b in batches] == [4, 2]
    np.testing.assert_array_equal(np.concatenate(batches), frames)
    streamed = preview.save_mp4(tmp_path / "streamed.mp4", iter(batches), fps=30)
    assert iio2.get_reader(streamed, format="FFMPEG").count_frames() == 6
    odd = preview.save_mp4(tmp_path / "odd.mp4", frames[:, :63, :95], fps=30)
    assert iio2.get_reader(odd, format="FFMPEG").get_data(0).shape == (64, 96, 3)
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["clip.gif", "clip.mp4", "odd.mp4", "still.png", "streamed.mp4"]
    with pytest.raises(ValueError, match="pick one"):
        preview.save_png(tmp_path / "many.png", frames)


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch):
    frames = np.zeros((2, 8, 8, 3), np.uint8)

    def broken(path, *args, **kwargs):
        Path(path).write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(iio, "imwrite", broken)
    target = tmp_path / "out.gif"
    target.write_bytes(b"old")
    with pytest.raises(OSError, match="disk full"):
        preview.save_gif(target, frames)
    assert target.read_bytes() == b"old", "the previous file is kept intact"
    assert [p.name for p in tmp_path.iterdir()] == ["out.gif"], "no temporary file left"


def test_bad_input_is_named():
    v, f = sphere()
    with pytest.raises(ValueError, match=r"faces\[0, 1\]"):
        preview.render_frames(v, np.array([[0, len(v), 1]]))
    bad = v.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match=r"vertices\[0, 5\]"):
        preview.render_frames(bad, f)
    with pytest.raises(ValueError, match="camera must be"):
        preview.render_frames(v, f, camera="orbit")
    with pytest.raises(ValueError, match="colors"):
        preview.render_frames(v, f, colors=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="coincide"):
        preview.render_frames(v, f, camera=((0, 0, 0), (0, 0, 0)))
    with pytest.raises(ValueError, match="width"):
        preview.render_frames(v, f, width=100000)
    with pytest.raises(ValueError, match="uint8"):
        preview.save_gif("never.gif", np.zeros((2, 4, 4, 3)))
    assert not Path("never.gif").exists()
    # Looking away from the object gives a blank image, detected as such.
    away = preview.render_frames(v, f, camera=((0, 0, 5), (0, 0, 10)), floor=False, width=32, height=24)
    assert preview.is_blank(away[0])


def read_obj_group(path: Path, group: str):
    """Vertices ``[n, 3]`` and triangulated faces ``[m, 3]`` of one group of an OBJ file."""
    verts, faces, current = [], [], None
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("g "):
            current = line.split(maxsplit=1)[1].strip()
        elif line.startswith("f ") and current == group:
            idx = [int(tok.split("/")[0]) - 1 for tok in line.split()[1:]]
            faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.array(verts, np.float32), np.array(faces, np.int32)


def test_real_character_renders(data_dir: Path):
    v, f = read_obj_group(data_dir / "characters/makehuman/base.obj", "body")
    assert len(f) == 2 * 13378
    frames = preview.render_frames(v, f, width=160, height=120, azimuth=0, elevation=5, floor=False)
    m = mask(frames[0])
    ys, xs = np.nonzero(m)
    # A standing figure: taller than wide in the image, centred.
    assert m.sum() > 800 and np.ptp(ys) > 1.5 * (np.percentile(xs, 95) - np.percentile(xs, 5))
    assert abs(np.median(xs) - 80) < 8


def test_cli_preview(tmp_path: Path):
    from dermis.cli import main

    v, f = cylinder()
    clip = np.stack([bend(v, a) for a in np.linspace(0, 60, 5)])
    npz = tmp_path / "clip.npz"
    np.savez(npz, vertices=clip, faces=f, height=clip[..., 1])
    assert main(["preview", str(npz), "-o", str(tmp_path / "a.gif"), "--size", "64x48", "--frames", "1:4"]) == 0
    assert iio.imread(tmp_path / "a.gif").shape[:3] == (3, 48, 64)
    assert main(["preview", str(npz), "-o", str(tmp_path / "b.png"), "--size", "64x48", "--scalars", "height", "--frame", "4"]) == 0
    assert iio.imread(tmp_path / "b.png").shape == (48, 64, 3)
    assert main(["preview", str(npz), "-o", str(tmp_path / "c.png"), "--scalars", "nope"]) == 1
    assert main(["preview", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "d.png")]) == 2
    assert not (tmp_path / "c.png").exists() and not (tmp_path / "d.png").exists()


def test_same_bytes_whatever_the_thread_count():
    script = (
        "import hashlib, numpy as np, sys; sys.path.insert(0, %r); import test_preview as t; "
        "v, f = t.sphere((0, 1, 0), 1.0, 16, 32); clip = np.stack([t.bend(v, a) for a in (0, 30, 60)]); "
        "print(hashlib.sha256(t.preview.render_frames(clip, f, width=120, height=90).tobytes()).hexdigest())"
    ) % str(Path(__file__).parent)
    digests = set()
    for threads in ("1", "2", "3"):
        env = dict(os.environ, RAYON_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1, digests


def test_frame_extents_match_numpy():
    # The core's per-frame bounds, which frame the camera and the floor (NaN included), == numpy's.
    from dermis import _core

    rng = np.random.default_rng(1)
    v = rng.normal(size=(130, 500, 3)).astype(np.float32)
    v[70, 3, 1] = np.nan
    lo, hi = _core.clip_bounds(v)
    np.testing.assert_array_equal(lo, v.min(axis=1))
    np.testing.assert_array_equal(hi, v.max(axis=1))
