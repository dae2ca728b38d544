"""Description of a character file, for ``dermis info``: as a dict (``--json``) and as text."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np


def _clip(name: str, motion: Any) -> dict[str, Any]:
    """A clip's name, duration (its last key time), number of keys and mean key rate."""
    keys = int(motion.num_frames)
    duration = float(motion.duration)
    times = motion.times
    if times is None:
        times = np.arange(keys, dtype=np.float64) / float(motion.fps)
    steps = np.diff(times)
    return {
        "name": name,
        "duration_s": duration,
        "keys": keys,
        "fps": float(motion.fps),
        "key_rate": (keys - 1) / duration if duration > 0 else float(motion.fps),
        "evenly_keyed": motion.times is None,
        "first_key_s": float(times[0]) if keys else None,
        "last_key_s": float(times[-1]) if keys else None,
        "min_interval_s": float(steps.min()) if len(steps) else None,
        "max_interval_s": float(steps.max()) if len(steps) else None,
    }


def character_info(
    path: str | os.PathLike[str],
    skeleton: str | os.PathLike[str] | None = None,
    weights: str | os.PathLike[str] | None = None,
    animation: str | None = None,
) -> dict[str, Any]:
    """What a character file holds, as plain data (what ``dermis info --json`` prints).

    Keys: ``file``, ``format``, ``name``, ``vertices``, ``faces``, ``uvs``, ``joints``,
    ``roots``, ``weights`` (K and influence counts, or None), ``bounding_box``, ``parts``
    (name, kind, joint, material, vertex and face counts, morph targets), ``materials`` (name,
    base colour, metallic, roughness, alpha mode, double sided, unlit, textures: slot → image),
    ``images`` (name, MIME type, bytes), ``clips`` (name, duration, keys, key rate, key
    times summary), ``humanoid`` (role → joint) and ``warnings`` (the reader's).

    ``animation`` restricts ``clips`` to that clip; a name the file lacks raises ``ValueError``
    naming those it has.
    """
    from dermis import load_character

    p = Path(path)
    c = load_character(p, skeleton=skeleton, weights=weights)
    v = c.vertices
    sk = c.skeleton
    w = c.weights
    images = c.images
    info: dict[str, Any] = {
        "file": str(p),
        "format": c.format,
        "name": c.name,
        "vertices": int(len(v)),
        "faces": int(len(c.faces)),
        "uvs": c.uvs is not None,
        "joints": len(sk),
        "roots": [sk.names[j] for j in np.flatnonzero(sk.parents < 0)],
        "weights": None,
        "bounding_box": None,
    }
    if w is not None:
        used = (w.values > 0).sum(axis=1)
        info["weights"] = {"k": int(w.k), "min_influences": int(used.min()) if len(used) else 0,
                           "max_influences": int(used.max()) if len(used) else 0,
                           "mean_influences": float(used.mean()) if len(used) else 0.0}
    if len(v):
        lo, hi = v.min(axis=0), v.max(axis=0)
        info["bounding_box"] = {"min": lo.tolist(), "max": hi.tolist(), "size": (hi - lo).tolist()}
    info["parts"] = [
        {"name": part.name, "kind": part.kind, "joint": part.joint, "material": part.material,
         "vertices": part.vertices[1] - part.vertices[0], "faces": part.faces[1] - part.faces[0],
         "morph_targets": part.morph_targets}
        for part in c.parts
    ]
    info["materials"] = [
        {"name": m.name, "base_color": list(m.base_color), "metallic": m.metallic, "roughness": m.roughness,
         "alpha_mode": m.alpha_mode, "double_sided": m.double_sided, "unlit": m.unlit,
         "textures": {slot: {"image": i, "name": images[i].name, "mime_type": images[i].mime_type}
                      for slot, i in m.textures.items()}}
        for m in c.materials
    ]
    info["images"] = [{"name": im.name, "mime_type": im.mime_type, "bytes": im.size} for im in images]
    clips = c.animations
    if animation is not None:
        if animation not in clips:
            have = ", ".join(repr(n) for n in clips) or "none"
            raise ValueError(f"{p}: no animation {animation!r} (the file has: {have})")
        clips = {animation: clips[animation]}
    info["clips"] = [_clip(name, m) for name, m in clips.items()]
    info["humanoid"] = dict(c.humanoid)
    info["warnings"] = list(c.warnings)
    return info


def format_character_info(info: dict[str, Any], detail: bool = False) -> list[str]:
    """Text lines of :func:`character_info`; ``detail`` adds each clip's key times summary."""
    fmt = lambda v: ", ".join(f"{x:.3f}" for x in v)  # noqa: E731
    lines = [
        f"character: {Path(info['file']).name} ({info['name']}), {(info['format'] or '?').upper()}",
        f"vertices: {info['vertices']}",
        f"faces: {info['faces']} triangles",
        f"uvs: {'yes' if info['uvs'] else 'no'}",
        f"joints: {info['joints']}" + (f" (root: {', '.join(info['roots'][:3])})" if info["roots"] else ""),
    ]
    w = info["weights"]
    lines.append("weights: none" if w is None else
                 f"weights: K={w['k']}, influences per vertex {w['min_influences']}..{w['max_influences']} "
                 f"(mean {w['mean_influences']:.2f})")
    bb = info["bounding_box"]
    if bb is not None:
        s = bb["size"]
        lines.append(f"bounding box: [{fmt(bb['min'])}] .. [{fmt(bb['max'])}] m (size {s[0]:.3f} x {s[1]:.3f} x {s[2]:.3f})")
    mats = info["materials"]
    lines.append(f"parts: {len(info['parts'])}")
    for part in info["parts"]:
        kind = part["kind"] + (f" on '{part['joint']}'" if part["joint"] else "")
        mat = "-" if part["material"] is None else f"'{mats[part['material']]['name']}'"
        morphs = f", {len(part['morph_targets'])} morph targets" if part["morph_targets"] else ""
        lines.append(f"  {part['name']}: {kind}, material {mat}, {part['vertices']} vertices, {part['faces']} faces{morphs}")
    lines.append(f"materials: {len(mats)}")
    for m in mats:
        tex = ", ".join(f"{slot} '{t['name']}' ({t['mime_type']})" for slot, t in m["textures"].items())
        lines.append(f"  {m['name']}: base colour ({fmt(m['base_color'])})" + (f", {tex}" if tex else ""))
    lines.append(f"images: {len(info['images'])}")
    for im in info["images"]:
        lines.append(f"  {im['name']}: {im['mime_type']}, {im['bytes']} bytes")
    lines.append(f"animations: {len(info['clips'])}" if info["clips"] else "animation: none")
    for clip in info["clips"]:
        keyed = "evenly keyed" if clip["evenly_keyed"] else "own key times"
        lines.append(f"  '{clip['name']}': {clip['keys']} frames at {clip['fps']:g} fps, {clip['duration_s']:.3f} s "
                     f"(last key), {clip['key_rate']:.4g} keys/s, {keyed}")
        if detail and clip["keys"]:
            lines.append(f"    keys from {clip['first_key_s']:.4f} s to {clip['last_key_s']:.4f} s")
            if clip["min_interval_s"] is not None:
                lines.append(f"    intervals {clip['min_interval_s']:.4f} .. {clip['max_interval_s']:.4f} s")
    if info["humanoid"]:
        lines.append(f"humanoid: {len(info['humanoid'])} bones")
        for role, joint in info["humanoid"].items():
            lines.append(f"  {role}: {joint}")
    for warning in info["warnings"]:
        lines.append(f"warning: {warning}")
    return lines


def describe_character(
    path: str | os.PathLike[str],
    skeleton: str | os.PathLike[str] | None = None,
    weights: str | os.PathLike[str] | None = None,
) -> list[str]:
    """Describe a character file in a few lines of text (``dermis info`` without ``--json``).

    Parameters
    ----------
    path : str or os.PathLike
        Any file :func:`dermis.load_character` reads (a MakeHuman base mesh binds to the rig
        beside it); ``skeleton`` (``.mhskel``) and ``weights`` (``.mhw``) name a MakeHuman rig
        explicitly.

    Returns
    -------
    list of str
        Format, vertices, faces, joints, weights, the bounding box in metres, parts,
        materials, images, animations (duration, keys, key rate), humanoid map, warnings.
    """
    return format_character_info(character_info(path, skeleton, weights))
