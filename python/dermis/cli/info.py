"""``dermis info FILE...``: what a file holds (joints, frames, fps, duration, bounding box).

Files are described by what their bytes say they are (the core's loaders recognise them);
Acclaim files come in pairs: an ``.asf`` followed by its ``.amc`` is one motion.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import dermis
from dermis import pipeline
from dermis.character_info import describe_character
from dermis.motion import Motion


def describe_motion(motion: Motion, title: str) -> list[str]:
    """Summary lines of a motion: joints, frames, fps, duration, bounding box of all joints."""
    skel = motion.skeleton
    roots = int(np.sum(skel.parents < 0))
    lines = [
        f"{title}",
        f"  joints        {len(skel)} ({roots} root{'s' if roots != 1 else ''})",
        f"  frames        {motion.num_frames}",
        f"  fps           {motion.fps:g}",
        f"  duration      {motion.duration:.3f} s",
    ]
    pos = motion.joint_positions().reshape(-1, 3) if motion.num_frames else skel.rest_world()[:, :3, 3]
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    fmt = lambda v: "(" + ", ".join(f"{x:.4g}" for x in v) + ")"  # noqa: E731
    lines.append(f"  bounding box  min {fmt(lo)}  max {fmt(hi)}  size {fmt(hi - lo)}")
    for w in motion.warnings:
        lines.append(f"  warning       {w}")
    return lines


def _describe_motion(paths: list[Path], args: argparse.Namespace) -> list[str]:
    if len(paths) == 1:
        return describe_motion(dermis.load_motion(paths[0], fps=args.fps), f"{paths[0]}: BVH motion")
    motion = dermis.load_motion(paths[0], paths[1], fps=args.fps, to_metres=args.to_metres)
    units = "metres" if args.to_metres else "file units"
    return describe_motion(motion, f"{paths[0]} + {paths[1]}: Acclaim ASF/AMC motion ({units})")


def _describe_character(paths: list[Path], args: argparse.Namespace) -> list[str]:
    return describe_character(paths[0])


def run(args: argparse.Namespace) -> int:
    if args.sample:
        print("\n".join(describe_motion(dermis.sample_motion(), "built-in sample: stick figure, two steps (ASF/AMC, metres)")))
        if not args.files:
            return 0
    if not args.files:
        print("dermis info: give FILE... or --sample")
        return 2
    from dermis._core import recognise

    for group in pipeline.group_files(args.files):
        describe = _describe_character if recognise(group[0]) == "character" else _describe_motion
        print("\n".join(describe(group, args)))
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("info", help="describe motion and character files: joints, frames, fps, duration, vertices, bounding box")
    p.add_argument("files", nargs="*", metavar="FILE", help=".bvh files, an .asf followed by its .amc, or .glb/.gltf/.obj characters")
    p.add_argument("--sample", action="store_true", help="describe the built-in sample skeleton and motion")
    p.add_argument("--fps", type=float, default=None, help="frame rate for Acclaim motions (default 120)")
    p.add_argument("--to-metres", action="store_true", help="Acclaim: convert lengths to metres (CMU convention)")
    p.set_defaults(run=run)
