"""Import a glTF, FBX or USD file with Blender's own importer and print, as one JSON line, each
object's type, the armature its Armature modifier deforms it with, its vertex groups and (armatures)
its bones; then, on a second line, the images it brought in. Run by Blender (``blender -b --python import_skinned.py -- FILE``) or by a Python with
Blender's ``bpy`` module (``python import_skinned.py FILE``)."""

import json
import sys

import bpy
import numpy

# Debian 12 pairs Blender 3.4 with numpy 1.24, which dropped the np.bool alias its glTF importer uses.
if not hasattr(numpy, "bool"):
    numpy.bool = bool

path = sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else sys.argv[1]
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.lower().endswith(".fbx"):
    bpy.ops.import_scene.fbx(filepath=path)
elif path.lower().endswith((".glb", ".gltf")):
    bpy.ops.import_scene.gltf(filepath=path)
else:
    bpy.ops.wm.usd_import(filepath=path)
out = []
for o in bpy.data.objects:
    armature = [m.object.name for m in getattr(o, "modifiers", []) if m.type == "ARMATURE" and m.object]
    bones = len(o.data.bones) if o.type == "ARMATURE" else 0
    out.append({"name": o.name, "type": o.type, "armature": armature, "groups": len(o.vertex_groups), "bones": bones})
images = [{"name": i.name, "packed": i.packed_file is not None, "size": list(i.size)} for i in bpy.data.images]
print("TWEENKIT " + json.dumps(out))
print("TWEENKIT-IMAGES " + json.dumps(images))
