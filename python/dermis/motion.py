"""Loading motion capture: BVH and Acclaim ASF/AMC, recognised by the core's one loader."""

from __future__ import annotations

import os

from dermis._core import Motion, sample_motion
from dermis import _core

__all__ = ["Motion", "load_motion", "sample_motion"]

PathLike = str | os.PathLike[str]


def load_motion(
    path: PathLike, amc_path: PathLike | None = None, fps: float | None = None, to_metres: bool = False, animation: str | None = None
) -> Motion:
    """Read a motion: ``load_motion("walk.bvh")``, ``load_motion("subject.asf", "clip.amc")`` or
    ``load_motion("hero.glb", animation="Run")``.

    Parameters
    ----------
    path : str or os.PathLike
        A BVH file, one file of an Acclaim pair (the ``.asf`` skeleton or the ``.amc`` motion;
        the two may be given in either order), or a glTF file (``.gltf``, ``.glb``, ``.vrm``;
        one without a mesh is fine). Formats are recognised by their bytes.
    amc_path : str or os.PathLike, optional
        The other file of an Acclaim pair.
    fps : float, optional
        Frame rate. Acclaim files store none: default 120 (the CMU capture rate). For BVH the
        default is ``1 / Frame Time`` from the file; a value given here overrides it. A glTF
        clip keeps its own key times (``Motion.times``) unless a rate is given: then it is
        resampled exactly (each channel by its own interpolation) at that rate.
    to_metres : bool, default False
        Acclaim only: convert lengths with ``metres = value * 0.0254 / length_scale`` (CMU).
    animation : str, optional
        glTF only: the name of the clip. Default: the first (``Motion.warnings`` names the
        others).

    Returns
    -------
    Motion
        ``.skeleton``, ``.fps``, ``.num_frames``, ``.local_transforms()`` ``[F, J, 4, 4]``,
        ``.world_transforms()`` ``[F, J, 4, 4]``, ``.joint_positions()`` ``[F, J, 3]`` (float64).

    Raises
    ------
    FileNotFoundError
        A file does not exist (``dermis.NotFoundError``).
    dermis.ParseError
        A file is malformed (``.path`` and ``.line`` say where), or is not a motion.
    dermis.InvalidInputError
        An Acclaim file without its partner, or two files that are not an ASF and an AMC.
    """
    paths = [path] if amc_path is None else [path, amc_path]
    return _core.load_motion(*paths, animation=animation, fps=fps, to_metres=to_metres)
