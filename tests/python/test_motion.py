"""Motion capture from Python: loading, shapes and dtypes, kinematics, BVH round trips, CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dermis
from dermis.cli import main

BVH = ["131_01", "131_02", "scaled_131_01", "walk1", "dance1", "zombieWalk1"]
ACCLAIM = [("zombie", "zombie"), ("lambada", "lambada"), ("backflip", "backflip"), ("charleston", "charleston1")]


def bvh_file(data_dir: Path, name: str) -> Path:
    return data_dir / "mocap" / "bvh" / f"{name}.bvh"


def acclaim_files(data_dir: Path, asf: str, amc: str) -> tuple[Path, Path]:
    d = data_dir / "mocap" / "asf-amc"
    return d / f"{asf}.asf", d / f"{amc}.amc"


def bone_lengths(motion: dermis.Motion) -> np.ndarray:
    """``[F, J-roots]`` distance of every non-root joint to its parent, in numpy."""
    pos = motion.joint_positions()
    parents = motion.skeleton.parents
    child = np.flatnonzero(parents >= 0)
    return np.linalg.norm(pos[:, child] - pos[:, parents[child]], axis=-1)


def numpy_fk(local: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Independent forward kinematics: ``world[:, j] = world[:, parent] @ local[:, j]``."""
    world = np.empty_like(local)
    for j, p in enumerate(parents):
        world[:, j] = local[:, j] if p < 0 else world[:, p] @ local[:, j]
    return world


def check_motion(m: dermis.Motion) -> None:
    f, j = m.num_frames, len(m.skeleton)
    for arr, shape in [(m.local_transforms(), (f, j, 4, 4)), (m.world_transforms(), (f, j, 4, 4)), (m.joint_positions(), (f, j, 3))]:
        assert arr.shape == shape and arr.dtype == np.float64
    assert m.skeleton.rest_local.shape == (j, 4, 4)
    assert m.skeleton.parents.dtype == np.int32
    world = m.world_transforms()
    np.testing.assert_allclose(world, numpy_fk(m.local_transforms(), m.skeleton.parents), atol=1e-9)
    np.testing.assert_array_equal(world[:, :, :3, 3], m.joint_positions())
    lengths = bone_lengths(m)
    assert np.abs(lengths - lengths[0]).max() < 1e-9


@pytest.mark.parametrize("name", BVH)
def test_every_bvh_loads(data_dir, name):
    m = dermis.load_motion(bvh_file(data_dir, name))
    check_motion(m)
    assert m.fps in (pytest.approx(120.0, abs=0.01), pytest.approx(24.0, abs=0.01))


@pytest.mark.parametrize("asf,amc", ACCLAIM)
def test_every_acclaim_pair_loads(data_dir, asf, amc):
    m = dermis.load_motion(*acclaim_files(data_dir, asf, amc))
    check_motion(m)
    assert m.fps == 120.0 and len(m.skeleton) == 31 and m.skeleton.names[0] == "root"


def test_acclaim_options_and_argument_order(data_dir):
    asf, amc = acclaim_files(data_dir, "backflip", "backflip")
    a = dermis.load_motion(asf, amc, fps=60.0, to_metres=True)
    b = dermis.load_motion(amc, asf)  # either order
    assert a.fps == 60.0 and b.fps == 120.0
    assert a.length_scale == b.length_scale == 0.45 and b.unit_scale == 1.0
    assert a.unit_scale == pytest.approx(0.0254 / 0.45, rel=1e-15)
    assert dermis.load_motion(bvh_file(data_dir, "dance1")).length_scale is None
    np.testing.assert_allclose(a.joint_positions(), b.joint_positions() * (1 / 0.45) * 2.54 / 100, atol=1e-9)


@pytest.mark.parametrize("name", ["131_01", "walk1"])
def test_bvh_round_trip(data_dir, tmp_path, name):
    m = dermis.load_motion(bvh_file(data_dir, name))
    out = tmp_path / "out.bvh"
    m.to_bvh(out)
    back = dermis.load_motion(out)
    assert back.skeleton.names == m.skeleton.names
    np.testing.assert_allclose(back.local_transforms(), m.local_transforms(), atol=1e-6)
    np.testing.assert_allclose(back.joint_positions(), m.joint_positions(), atol=1e-6)
    assert not list(tmp_path.glob(".*tmp")), "no temporary file left behind"


def test_acclaim_to_bvh_keeps_positions(data_dir, tmp_path):
    m = dermis.load_motion(*acclaim_files(data_dir, "charleston", "charleston1"))
    out = tmp_path / "c.bvh"
    m.to_bvh(out)
    back = dermis.load_motion(out)
    np.testing.assert_allclose(back.joint_positions(), m.joint_positions(), atol=1e-6)
    assert "End Site" in out.read_text()


def test_motion_from_arrays_and_skeleton_constructor():
    names = ["hips", "knee", "foot"]
    rest = np.tile(np.eye(4), (3, 1, 1))
    rest[1, :3, 3] = [0, -1, 0]
    rest[2, :3, 3] = [0, -1, 0]
    skel = dermis.Skeleton(names, [-1, 0, 1], rest)
    local = np.tile(rest, (2, 1, 1, 1))
    # Frame 1: the knee bends 90° about x, so the foot moves from -y to +z... by hand:
    c, s = 0.0, 1.0
    local[1, 1, :3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    m = dermis.Motion(skel, local, 30.0)
    p = m.joint_positions()
    np.testing.assert_allclose(p[0], [[0, 0, 0], [0, -1, 0], [0, -2, 0]], atol=1e-12)
    np.testing.assert_allclose(p[1], [[0, 0, 0], [0, -1, 0], [0, -1, -1]], atol=1e-12)
    assert m.num_frames == 2 and m.fps == 30.0 and m.duration == pytest.approx(2 / 30)
    with pytest.raises(ValueError, match="parents must come before"):
        dermis.Skeleton(names, [1, -1, 1], rest)
    with pytest.raises(ValueError, match=r"shape \[F, 3, 4, 4\]"):
        dermis.Motion(skel, local[:, :2], 30.0)
    bad = local.copy()
    bad[1, 2, 0, 3] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        dermis.Motion(skel, bad, 30.0)
    with pytest.raises(ValueError, match="positive frame rate"):
        dermis.Motion(skel, local, 0.0)


def test_bad_files_raise_value_error_with_file_and_line(data_dir, tmp_path):
    text = bvh_file(data_dir, "walk1").read_text().splitlines()
    last = len(text)
    text[-1] = text[-1].replace(" ", " zz ", 1)
    bad = tmp_path / "bad.bvh"
    bad.write_text("\n".join(text))
    with pytest.raises(ValueError, match=rf"bad\.bvh:{last}: frame 14, joint 'Root' Yposition: expected a finite number, found 'zz'"):
        dermis.load_motion(bad)
    asf, amc = acclaim_files(data_dir, "backflip", "backflip")
    lines = amc.read_text().splitlines()
    i = next(k for k, l in enumerate(lines) if l.startswith("lfemur "))
    lines[i] = "lfemur 1 2"
    bad_amc = tmp_path / "bad.amc"
    bad_amc.write_text("\n".join(lines))
    with pytest.raises(ValueError, match=rf"bad\.amc:{i + 1}: bone 'lfemur' expects 3 values, found 2"):
        dermis.load_motion(asf, bad_amc)
    with pytest.raises(FileNotFoundError):
        dermis.load_motion(tmp_path / "missing.bvh")
    junk = tmp_path / "x.fbx"
    junk.write_bytes(b"\x00\x01garbage")
    with pytest.raises(dermis.ParseError, match=r"x\.fbx: not a motion file"):
        dermis.load_motion(junk)
    with pytest.raises(ValueError, match="needs both files"):
        dermis.load_motion(asf)


def test_sample_motion():
    m = dermis.sample_motion()
    check_motion(m)
    assert (len(m.skeleton), m.num_frames, m.fps) == (9, 9, 4.0)


def test_cli_info(data_dir, capsys):
    asf, amc = acclaim_files(data_dir, "backflip", "backflip")
    assert main(["info", str(bvh_file(data_dir, "walk1")), str(asf), str(amc)]) == 0
    out = capsys.readouterr().out
    assert "joints        75 (1 root)" in out and "frames        14" in out and "fps           23.99" in out
    assert "frames        247" in out and "duration      2.058 s" in out and "bounding box" in out
    assert main(["info", "--sample"]) == 0
    assert "joints        9" in capsys.readouterr().out
    assert main(["info", str(amc)]) == 1
    assert "must follow its .asf" in capsys.readouterr().err
    assert main(["info", "nope.bvh"]) == 2


def test_cli_convert(data_dir, tmp_path, capsys):
    asf, amc = acclaim_files(data_dir, "backflip", "backflip")
    out = tmp_path / "bf.bvh"
    assert main(["convert", str(asf), str(amc), str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    back = dermis.load_motion(out)
    np.testing.assert_allclose(back.joint_positions(), dermis.load_motion(asf, amc).joint_positions(), atol=1e-6)
    out2 = tmp_path / "again.bvh"
    assert main(["convert", str(out), str(out2)]) == 0
    assert main(["convert", str(out), str(tmp_path / "x.txt")]) == 2
    # A bad input leaves no output behind.
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n")
    target = tmp_path / "never.bvh"
    assert main(["convert", str(bad), str(target)]) == 1
    assert "bad.bvh:" in capsys.readouterr().err
    assert not target.exists()


def test_cli_runs_as_a_program(data_dir):
    r = subprocess.run([sys.executable, "-m", "dermis", "info", str(bvh_file(data_dir, "dance1"))], capture_output=True, text=True)
    assert r.returncode == 0 and "frames        1" in r.stdout


def test_written_bvh_reads_in_the_independent_bvh_package(data_dir, tmp_path):
    bvh = pytest.importorskip("bvh")
    asf, amc = acclaim_files(data_dir, "backflip", "backflip")
    m = dermis.load_motion(asf, amc)
    out = tmp_path / "bf.bvh"
    m.to_bvh(out)
    other = bvh.Bvh(out.read_text())
    assert other.get_joints_names() == m.skeleton.names
    assert other.nframes == m.num_frames and other.frame_time == pytest.approx(1 / 120)
    offsets = np.array([other.joint_offset(n) for n in m.skeleton.names])
    np.testing.assert_allclose(offsets, m.skeleton.rest_local[:, :3, 3], atol=1e-9)
    # Root position channels of the last frame: the root's world position (offset 0).
    root = m.skeleton.names[0]
    xyz = other.frame_joint_channels(m.num_frames - 1, root, ["Xposition", "Yposition", "Zposition"])
    np.testing.assert_allclose(xyz, m.joint_positions()[-1, 0], atol=1e-8)


def test_gltf_clip_loads_by_name_with_its_own_keys(data_dir: Path) -> None:
    knight = data_dir / "characters" / "corpus" / "quaternius_knight" / "KnightCharacter.glb"
    first = dermis.load_motion(knight)
    assert any("12 animations" in w for w in first.warnings)
    run = dermis.load_motion(knight, animation="HumanArmature|Run")
    times = run.times
    assert times is not None and times.dtype == np.float64 and times.shape == (run.num_frames,)
    assert np.all(np.diff(times) > 0)
    assert run.duration == pytest.approx(float(times[-1]))
    # Sampling at its own times gives its frames back; resampling is even.
    again = run.sample(times)
    np.testing.assert_allclose(again.local_transforms(), run.local_transforms(), atol=1e-12)
    even = dermis.load_motion(knight, animation="HumanArmature|Run", fps=30.0)
    assert even.fps == 30.0 and even.num_frames >= int(run.duration * 30)
    assert run.resample(30.0).times is None
    with pytest.raises(dermis.InvalidInputError, match="Moonwalk"):
        dermis.load_motion(knight, animation="Moonwalk")
