"""Run by a Python with Blender's ``bpy`` module (``python import_skinned_bpy.py FILE``): import a USD
or glTF file with Blender's own importer and print, as one JSON line, each object's type, the
armature its Armature modifier deforms it with, its vertex groups and (armatures) its bones."""

import json
import sys

import bpy

path = sys.argv[1]
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.endswith((".glb", ".gltf")):
    bpy.ops.import_scene.gltf(filepath=path)
else:
    bpy.ops.wm.usd_import(filepath=path)
out = []
for o in bpy.data.objects:
    armature = [m.object.name for m in getattr(o, "modifiers", []) if m.type == "ARMATURE" and m.object]
    bones = len(o.data.bones) if o.type == "ARMATURE" else 0
    out.append({"name": o.name, "type": o.type, "armature": armature, "groups": len(o.vertex_groups), "bones": bones})
print("TWEENKIT " + json.dumps(out))
