"""Run by Blender (``blender -b --python import_fbx.py -- FILE``): import an FBX and print, as one
JSON line, its armatures' names and bone counts, its mesh count and each action's frame range."""

import json
import sys

import bpy

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=path)
bones = [len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"]
armatures = [o.name for o in bpy.data.objects if o.type == "ARMATURE"]
actions = {a.name: [float(a.frame_range[0]), float(a.frame_range[1])] for a in bpy.data.actions}
meshes = sum(o.type == "MESH" for o in bpy.data.objects)
print("TWEENKIT " + json.dumps({"bones": bones, "armatures": armatures, "meshes": meshes, "actions": actions}))
