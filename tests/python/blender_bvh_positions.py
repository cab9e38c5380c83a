"""Run inside Blender (`blender -b --factory-startup --python THIS -- IN.bvh OUT.json`): imports a
BVH with Blender's own importer, as a user would (File > Import > BVH, scale 0.01, Y up), and
writes every pose bone's head in world space (Blender's Z-up metres) for each frame of the action.

Debian 12's Blender 3.4.1 runs on Python 3.11, where its BVH importer's open(path, 'rU') fails
("invalid mode: 'rU'"); the importer's `open` is given the mode without the 'U' (the same file
read as text with universal newlines, which is what 'rU' meant)."""

import builtins
import json
import sys

import bpy

bvh, out = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_factory_settings(use_empty=True)
import io_anim_bvh.import_bvh as importer  # noqa: E402  (an add-on: importable once Blender has started)

importer.open = lambda path, mode="r", *args, **kw: builtins.open(path, mode.replace("U", ""), *args, **kw)
bpy.ops.import_anim.bvh(filepath=bvh, global_scale=0.01, axis_forward="-Z", axis_up="Y", update_scene_fps=True)
armature = bpy.context.view_layer.objects.active
scene = bpy.context.scene
first, last = (int(round(v)) for v in armature.animation_data.action.frame_range)
frames = []
for f in range(first, last + 1):
    scene.frame_set(f)
    frames.append({bone.name: list(armature.matrix_world @ bone.head) for bone in armature.pose.bones})
with open(out, "w") as f:
    json.dump({"fps": scene.render.fps / scene.render.fps_base, "frames": frames}, f)
