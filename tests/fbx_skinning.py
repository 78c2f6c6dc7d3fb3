"""ufbx's own skinning of an FBX file's meshes at a time, run in a child process by the tests
(``python fbx_skinning.py FILE SECONDS``): prints a JSON list of each skinned mesh's points (in
the file's space; meshes with no skin, whose points ufbx leaves local, are left out).
ufbx's binding crashes on lists read twice, so each list here is read once, by index."""

import json
import os
import sys

import numpy as np
import ufbx

path, t = sys.argv[1], float(sys.argv[2])
scene = ufbx.load_file(path)
stacks = scene.anim_stacks
stack = stacks[0]
del stacks
evaluated = ufbx.evaluate_scene(scene, stack.anim, t, evaluate_skinning=True)
meshes = evaluated.meshes
out = []
for i in range(len(meshes)):
    mesh = meshes[i]  # each wrapper held while what it hands out is read
    if mesh.skinned_is_local:
        continue
    position = mesh.skinned_position
    values = position.values
    out.append(np.array([(v.x, v.y, v.z) for v in [values[k] for k in range(len(values))]]).tolist())
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)  # ufbx's binding frees its wrappers wrongly at exit
