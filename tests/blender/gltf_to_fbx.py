"""Run inside Blender (``blender -b --factory-startup --python gltf_to_fbx.py -- IN.glb OUT.fbx``).

Imports a glTF/GLB with Blender's importer and exports it as binary FBX for the FBX reader's
cross-check: metres kept (`apply_scale_options='FBX_SCALE_ALL'`, scale 1, so the file says
UnitScaleFactor 100 and no object is scaled), axes baked into the data
(`bake_space_transform`, Y up, -Z forward as Blender writes glTF-facing characters), no
leaf bones added (`add_leaf_bones=False`), the deforming bones only, no animation (the
check compares the bind pose).
"""

import sys

import bpy
import numpy as np

# Blender 3.4's glTF importer calls `np.bool`, an alias NumPy 1.24 removed (see import_gltf.py).
if "bool" not in np.__dict__:
    np.bool = bool

src, out = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
bpy.ops.export_scene.fbx(
    filepath=out,
    use_selection=False,
    object_types={"ARMATURE", "MESH"},
    apply_unit_scale=True,
    apply_scale_options="FBX_SCALE_ALL",
    global_scale=1.0,
    bake_space_transform=True,
    axis_forward="-Z",
    axis_up="Y",
    add_leaf_bones=False,
    use_armature_deform_only=False,
    bake_anim=False,
    path_mode="AUTO",
)
print("EXPORTED", out)
