"""The exception tree: every core error kind arrives as its own class under ``dermis.Error``,
with the place it names (path, line, JSON pointer) as attributes."""

from __future__ import annotations

import pytest

import dermis


def test_the_tree():
    assert issubclass(dermis.ParseError, dermis.Error) and issubclass(dermis.ParseError, ValueError)
    assert issubclass(dermis.InvalidInputError, dermis.Error) and issubclass(dermis.InvalidInputError, ValueError)
    assert issubclass(dermis.RetargetError, dermis.Error) and issubclass(dermis.RetargetError, ValueError)
    assert issubclass(dermis.NotFoundError, dermis.IoError) and issubclass(dermis.NotFoundError, FileNotFoundError)
    assert issubclass(dermis.IoError, OSError)


def test_missing_files_raise_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        dermis.load_character(tmp_path / "missing.glb")
    assert isinstance(e.value, dermis.Error)
    assert e.value.filename == str(tmp_path / "missing.glb")
    with pytest.raises(FileNotFoundError):
        dermis.load_motion(tmp_path / "missing.bvh")


def test_truncated_glb_is_a_parse_error_with_its_path(tmp_path, data_dir):
    whole = (data_dir / "characters" / "cesiumman" / "CesiumMan.glb").read_bytes()
    for cut in (10, 30, len(whole) // 2):
        bad = tmp_path / f"cut{cut}.glb"
        bad.write_bytes(whole[:cut])
        with pytest.raises(dermis.ParseError) as e:
            dermis.load_character(bad)
        assert e.value.path == str(bad), (cut, e.value)
        assert str(bad) in str(e.value)


def test_bvh_bad_number_names_its_line(tmp_path, data_dir):
    lines = (data_dir / "mocap" / "bvh" / "131_01.bvh").read_text().splitlines()
    motion_at = next(i for i, line in enumerate(lines) if line.strip().startswith("Frame Time"))
    n = motion_at + 1 + 10  # the 11th frame's row, 0-based
    values = lines[n].split()
    values[5] = "12.3.4"
    lines[n] = " ".join(values)
    bad = tmp_path / "bad.bvh"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(dermis.ParseError) as e:
        dermis.load_motion(bad)
    assert e.value.line == n + 1
    assert e.value.path == str(bad)
    assert e.value.pointer is None


def test_gltf_errors_carry_a_json_pointer(tmp_path, data_dir):
    import json
    import struct

    data = (data_dir / "characters" / "cesiumman" / "CesiumMan.glb").read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    doc["accessors"][0]["count"] = 10**7  # runs past the end of its buffer view
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    rest = data[20 + length:]
    glb = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + len(rest)) + struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    bad = tmp_path / "bad.glb"
    bad.write_bytes(glb)
    with pytest.raises(dermis.ParseError) as e:
        dermis.load_character(bad)
    assert e.value.pointer is not None and e.value.pointer.startswith("/accessors/0"), e.value


def test_bad_arguments_are_invalid_input(data_dir):
    with pytest.raises(dermis.InvalidInputError):
        dermis.skin([[0, 0, 0]], dermis.Weights([[0]], [[1.0]]), [[[1.0] * 4] * 4] * 2, method="nope")
    with pytest.raises(dermis.InvalidInputError, match="faces"):
        dermis.save_obj("/tmp/never.obj", [[0, 0, 0]], [[0, 1, 2]])
