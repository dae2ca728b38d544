"""Joint maps found from the skeletons' structure: ``dermis.joint_map``, ``joint_roles``,
partial user maps, the refusal of non-bipeds, and the ``dermis map`` command."""

import json
import subprocess
import sys

import pytest

import dermis


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "dermis", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def knight(data_dir):
    return dermis.load_character(data_dir / "characters" / "corpus" / "quaternius_knight" / "KnightCharacter.glb")


@pytest.fixture(scope="module")
def walk(data_dir):
    return dermis.load_motion(data_dir / "mocap" / "bvh" / "131_01.bvh")


def test_joint_map_pairs_roles_on_a_rig_no_preset_knew(knight, walk):
    m = dermis.joint_map(walk, knight)
    assert m["UpperLeg.L"] == "LeftHip" and m["LowerLeg.R"] == "RightKnee"
    assert m["Foot.L"] == "LeftAnkle"  # the IK foot, parented to the root
    assert m["UpperArm.R"] == "RightShoulder" and m["Palm.L"] in ("LeftWrist", "lhand")
    assert "PoleTarget.L" not in m  # control bones are left alone
    rows, notes = dermis.joint_roles(walk, knight)
    assert {r["character"]: r["motion"] for r in rows} == m
    thigh = next(r for r in rows if r["role"] == "thigh.L")
    assert thigh["character"] == "UpperLeg.L" and 0.0 < thigh["confidence"] <= 1.0 and "name agrees" in thigh["evidence"]
    assert any("toe" in n for n in notes)
    r = dermis.retarget(walk, knight)
    assert r.map_source == "roles" and r.mapping == m and len(r.roles) == len(m)


def test_partial_map_overrides_only_what_it_names(knight, walk):
    auto = dermis.joint_map(walk, knight)
    m = dermis.joint_map(walk, knight, mapping={"Head": None, "Neck": "Head"})
    assert "Head" not in m and m["Neck"] == "Head"
    assert {k: v for k, v in m.items() if k != "Neck"} == {k: v for k, v in auto.items() if k not in ("Head", "Neck")}
    r = dermis.retarget(walk, knight, mapping={"Head": None})
    assert r.map_source == "roles + user" and "Head" not in r.mapping


def test_non_bipeds_are_refused_unless_mapped(data_dir, walk):
    horse = dermis.load_character(data_dir / "characters" / "corpus" / "quaternius_horse" / "Horse.glb")
    with pytest.raises(dermis.RetargetError, match="not a biped"):
        dermis.joint_map(walk, horse)
    r = dermis.retarget(walk, horse, mapping={"Body": "Hips", "Back": "Chest"})
    assert r.map_source == "user" and r.mapping == {"Body": "Hips", "Back": "Chest"}


def test_cli_map_prints_the_table_and_writes_the_map_retarget_reads(tmp_path, data_dir):
    knight = data_dir / "characters" / "corpus" / "quaternius_knight" / "KnightCharacter.glb"
    asf, amc = data_dir / "mocap" / "asf-amc" / "zombie.asf", data_dir / "mocap" / "asf-amc" / "zombie.amc"
    out = tmp_path / "knight.json"
    proc = run_cli("map", str(knight), str(asf), str(amc), "-o", str(out), "--evidence")
    assert proc.returncode == 0, proc.stderr
    assert "thigh.L" in proc.stdout and "UpperLeg.L" in proc.stdout and "lfemur" in proc.stdout
    assert "IK foot" in proc.stdout
    written = json.loads(out.read_text())
    assert written["LowerArm.L"] == "lradius" and written["Body"] == "root"
    glb = tmp_path / "k.glb"
    proc = run_cli("retarget", str(knight), str(asf), str(amc), "--map", str(out), "-o", str(glb))
    assert proc.returncode == 0, proc.stderr
    assert "roles + user" in proc.stdout


def test_cli_map_refuses_a_spider_with_exit_code_1(data_dir):
    spider = data_dir / "characters" / "corpus" / "quaternius_spider" / "Spider.glb"
    proc = run_cli("map", str(spider), str(data_dir / "mocap" / "bvh" / "131_01.bvh"))
    assert proc.returncode == 1
    assert "not a biped" in proc.stderr and "--map" in proc.stderr


def test_animate_prints_the_roles_it_used(tmp_path, data_dir):
    witch = data_dir / "characters" / "corpus" / "quaternius_modular_women_witch" / "Witch.glb"
    proc = run_cli("animate", str(witch), str(data_dir / "mocap" / "bvh" / "131_01.bvh"), "--frames", "0:20",
                   "--skinning", "lbs", "-o", str(tmp_path / "w.glb"))
    assert proc.returncode == 0, proc.stderr
    assert "roles (" in proc.stdout and "thigh.L UpperLeg.L <- LeftHip" in proc.stdout
