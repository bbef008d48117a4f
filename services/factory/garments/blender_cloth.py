"""Cloth simulation of a sewn garment on the avatar, run inside Blender (the ``bpy`` wheel).

Run as ``python blender_cloth.py JOB.npz OUT.npz`` with the Blender virtualenv's Python;
it imports nothing from this project. Coordinates stay in glTF's frame (Y up): the scene's
gravity is set along -Y.

JOB.npz holds ``body (k, nb, 3)``: body shapes to blend through (key 0 is the start; each
next one is reached over ``morph_frames``), ``body_faces``, ``garment (n, 3)`` initial
positions, ``rest (n, 3)`` flat pattern (the cloth's rest shape), ``faces``, ``seams
(s, 2)`` sewn vertex pairs, ``shrink (n,)`` per-vertex shrink factor, and the schedule:
``sew_frames`` (gravity off), ``settle_frames``, ``morph_frames``, ``final_frames``; and
the fabric: ``quality`` (solver steps per frame), ``mass`` (kg per vertex), ``tension``,
``shear``, ``bending`` (Blender's stiffness units), ``sewing_force`` (0: unbounded).
OUT.npz gets ``snapshots (k, n, 3)``: the garment after settling on every body key.
"""

import sys

import bpy
import numpy as np


def _mesh_object(name, vertices, faces, edges=()):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices.tolist(), [tuple(e) for e in edges], faces.tolist())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _keyframe(target, path, frame, value):
    setattr(target, path, value)
    target.keyframe_insert(path, frame=frame)


def simulate(job):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.gravity = (0.0, -9.81, 0.0)
    bodies = job["body"]
    sew, settle = int(job["sew_frames"]), int(job["settle_frames"])
    morph, final = int(job["morph_frames"]), int(job["final_frames"])

    body = _mesh_object("body", bodies[0], job["body_faces"])
    body.shape_key_add(name="basis")
    keys = []
    for k in range(1, len(bodies)):
        key = body.shape_key_add(name=f"key{k}")
        key.data.foreach_set("co", bodies[k].astype(np.float32).ravel())
        keys.append(key)
    collision = body.modifiers.new("collision", "COLLISION")
    collision.settings.thickness_outer = 0.004
    collision.settings.thickness_inner = 0.02
    collision.settings.cloth_friction = 8.0
    collision.settings.damping = 0.5

    garment = _mesh_object("garment", job["garment"], job["faces"], job["seams"])
    garment.shape_key_add(name="basis")
    # The rest shape is the flat pattern. Blender 4.5 ignores ``rest_shape_key`` here (the
    # cloth keeps its start lengths), so the pattern is a shape key switched on at frame 2
    # with a dynamic base mesh: rest lengths follow the input mesh, positions stay simulated.
    rest = garment.shape_key_add(name="pattern")
    rest.data.foreach_set("co", job["rest"].astype(np.float32).ravel())
    _keyframe(rest, "value", 1, 0.0)
    _keyframe(rest, "value", 2, 1.0)
    group = garment.vertex_groups.new(name="shrink")
    shrink = job["shrink"]
    for i in np.flatnonzero(shrink > 0):
        group.add([int(i)], float(shrink[i] / shrink.max()), "REPLACE")

    cloth = garment.modifiers.new("cloth", "CLOTH")
    s = cloth.settings
    s.quality = int(job["quality"])
    s.mass = float(job["mass"])
    s.air_damping = 2.0
    s.tension_stiffness = s.compression_stiffness = float(job["tension"])
    s.shear_stiffness = float(job["shear"])
    s.bending_stiffness = float(job["bending"])
    s.tension_damping = s.compression_damping = s.shear_damping = 5.0
    s.use_sewing_springs = True
    s.sewing_force_max = float(job["sewing_force"])  # 0: unbounded
    s.use_dynamic_mesh = True
    if shrink.max() > 0:
        # Shrinking runs from shrink_min (weight 0) to shrink_max (weight 1) of the group.
        s.vertex_group_shrink = "shrink"
        s.shrink_min = 0.0
        s.shrink_max = float(shrink.max())
    c = cloth.collision_settings
    c.collision_quality = 3
    c.distance_min = 0.004
    c.use_self_collision = False

    end = sew + settle + (len(bodies) - 1) * (morph + settle) + final
    scene.frame_start, scene.frame_end = 1, end
    cloth.point_cache.frame_start, cloth.point_cache.frame_end = 1, end
    _keyframe(s.effector_weights, "gravity", 1, 0.0)
    _keyframe(s.effector_weights, "gravity", sew, 0.0)
    _keyframe(s.effector_weights, "gravity", sew + settle // 2, 1.0)

    capture = [sew + settle]
    frame = sew + settle
    for k, key in enumerate(keys):
        _keyframe(key, "value", frame, 0.0)
        _keyframe(key, "value", frame + morph, 1.0)
        if k > 0:  # blend from the previous key to this one
            _keyframe(keys[k - 1], "value", frame, 1.0)
            _keyframe(keys[k - 1], "value", frame + morph, 0.0)
        frame += morph + settle
        capture.append(frame)
    capture[-1] = end

    snapshots = []
    n = len(job["garment"])
    for f in range(1, end + 1):
        scene.frame_set(f)
        if f in capture:
            evaluated = garment.evaluated_get(bpy.context.evaluated_depsgraph_get())
            co = np.empty(n * 3, dtype=np.float32)
            evaluated.data.vertices.foreach_get("co", co)
            snapshots.append(co.reshape(n, 3).copy())
    return np.stack(snapshots)


if __name__ == "__main__":
    job_path, out_path = sys.argv[-2], sys.argv[-1]
    with np.load(job_path) as data:
        job = {k: data[k] for k in data.files}
    np.savez(out_path, snapshots=simulate(job))
