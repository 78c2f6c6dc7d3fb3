"""Run by Blender (``blender -b --python import_fbx.py -- FILE``): import an FBX and print, as one
JSON line, its armatures' bone counts and each action's frame range."""

import json
import sys

import bpy

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.fbx(filepath=path)
bones = [len(o.data.bones) for o in bpy.data.objects if o.type == "ARMATURE"]
actions = {a.name: [float(a.frame_range[0]), float(a.frame_range[1])] for a in bpy.data.actions}
print("TWEENKIT " + json.dumps({"bones": bones, "actions": actions}))
