"""``dermis info FILE...``: what a file holds.

Characters (glTF/GLB/VRM, FBX, OBJ, MakeHuman): format, vertices, faces, parts, materials,
images, clips, humanoid map, joints and the reader's warnings. Motions (BVH, ASF+AMC): joints,
frames, fps, duration, bounding box. Files are described by what their bytes say they are (the
core's loaders recognise them); Acclaim files come in pairs: an ``.asf`` followed by its
``.amc`` is one motion.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

import dermis
from dermis import pipeline
from dermis.character_info import character_info, format_character_info
from dermis.motion import Motion

HELP = """\
Describe motion and character files.

For a character: its format, vertices and faces, its parts (one per mesh of the file: name,
kind - skinned, rigid on a joint, or static - material, vertex and face counts), materials
(base colour, textures), images, every animation clip (duration = its last key time, number
of keys, key rate), the VRM humanoid map, joints, and what the reader warned about (e.g. node
rest transforms that disagree with the bind pose; dermis then uses the bind pose).
For a motion: joints, frames, fps, duration and the bounding box of its joints.

examples:
  dermis info KnightCharacter.glb
  dermis info KnightCharacter.glb --animation 'HumanArmature|Run'
  dermis info Male_Casual.fbx --json
  dermis info 131_01.bvh 05.asf 05_01.amc
"""


def motion_info(motion: Motion, file: str, format: str) -> dict[str, Any]:
    """A motion's joints, frames, fps, duration and bounding box of all joints, as plain data."""
    skel = motion.skeleton
    pos = motion.joint_positions().reshape(-1, 3) if motion.num_frames else skel.rest_world()[:, :3, 3]
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    return {
        "file": file, "format": format, "joints": len(skel), "roots": int(np.sum(skel.parents < 0)),
        "frames": int(motion.num_frames), "fps": float(motion.fps), "duration_s": float(motion.duration),
        "bounding_box": {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()},
        "warnings": list(motion.warnings),
    }


def describe_motion(motion: Motion, title: str) -> list[str]:
    """Summary lines of a motion: joints, frames, fps, duration, bounding box of all joints."""
    info = motion_info(motion, title, "")
    roots = info["roots"]
    fmt = lambda v: "(" + ", ".join(f"{x:.4g}" for x in v) + ")"  # noqa: E731
    bb = info["bounding_box"]
    lines = [
        f"{title}",
        f"  joints        {info['joints']} ({roots} root{'s' if roots != 1 else ''})",
        f"  frames        {info['frames']}",
        f"  fps           {info['fps']:g}",
        f"  duration      {info['duration_s']:.3f} s",
        f"  bounding box  min {fmt(bb['min'])}  max {fmt(bb['max'])}  size {fmt(bb['size'])}",
    ]
    for w in info["warnings"]:
        lines.append(f"  warning       {w}")
    return lines


def _load_motion(paths: list[Path], args: argparse.Namespace) -> tuple[Motion, str, str]:
    if len(paths) == 1:
        return dermis.load_motion(paths[0], fps=args.fps), f"{paths[0]}", "bvh"
    motion = dermis.load_motion(paths[0], paths[1], fps=args.fps, to_metres=args.to_metres)
    return motion, f"{paths[0]} + {paths[1]}", "asf+amc"


def run(args: argparse.Namespace) -> int:
    if args.sample:
        sample = dermis.sample_motion()
        if args.json:
            print(json.dumps(motion_info(sample, "builtin", "asf+amc"), indent=2))
        else:
            print("\n".join(describe_motion(sample, "built-in sample: stick figure, two steps (ASF/AMC, metres)")))
        if not args.files:
            return 0
    if not args.files:
        print("dermis info: give FILE... or --sample", file=__import__("sys").stderr)
        return 2
    from dermis._core import recognise

    described: list[dict[str, Any]] = []
    for group in pipeline.group_files(args.files):
        if recognise(group[0]) == "character":
            info = character_info(group[0], animation=args.animation)
            if args.json:
                described.append(info)
            else:
                print("\n".join(format_character_info(info, detail=args.animation is not None)))
        else:
            motion, title, fmt = _load_motion(group, args)
            if args.json:
                described.append(motion_info(motion, title, fmt))
            else:
                units = "" if fmt == "bvh" else (" (metres)" if args.to_metres else " (file units)")
                kind = "BVH motion" if fmt == "bvh" else "Acclaim ASF/AMC motion"
                print("\n".join(describe_motion(motion, f"{title}: {kind}{units}")))
    if args.json:
        print(json.dumps(described[0] if len(described) == 1 else described, indent=2))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("info", help="describe character and motion files: parts, materials, clips, "
                              "humanoid map, warnings; joints, frames, fps, duration",
                              description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="*", metavar="FILE",
                   help=".glb/.gltf/.vrm/.fbx/.obj characters, .bvh files, or an .asf followed by its .amc")
    p.add_argument("--json", action="store_true",
                   help="print JSON instead of text (one object for one file, else a list)")
    p.add_argument("--animation", metavar="NAME",
                   help="characters: list only this clip, with its key times (first, last, shortest and longest interval)")
    p.add_argument("--sample", action="store_true", help="describe the built-in sample skeleton and motion")
    p.add_argument("--fps", type=float, default=None, help="frame rate for Acclaim motions (default 120)")
    p.add_argument("--to-metres", action="store_true", help="Acclaim: convert lengths to metres (CMU convention)")
    p.set_defaults(run=run)
