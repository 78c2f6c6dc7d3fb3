"""Run by Blender (``blender -b --python import_skinned.py -- FILE``): import a glTF or FBX and print, as
one JSON line, each object's type, the armature its Armature modifier deforms it with, and its
vertex groups (a skinned mesh has both)."""

import json
import sys

import bpy
import numpy

# Debian 12 pairs Blender 3.4 with numpy 1.24, which dropped the np.bool alias its glTF importer uses.
if not hasattr(numpy, "bool"):
    numpy.bool = bool

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.lower().endswith(".fbx"):
    bpy.ops.import_scene.fbx(filepath=path)
else:
    bpy.ops.import_scene.gltf(filepath=path)
out = []
for o in bpy.data.objects:
    armature = [m.object.name for m in getattr(o, "modifiers", []) if m.type == "ARMATURE" and m.object]
    parent = o.parent.type if o.parent else None
    out.append(
        {
            "name": o.name,
            "type": o.type,
            "armature": armature or ([o.parent.name] if parent == "ARMATURE" and o.parent_type == "ARMATURE" else []),
            "groups": len(o.vertex_groups),
        }
    )
print("TWEENKIT " + json.dumps(out))
