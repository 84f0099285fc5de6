# Headless Blender as a glTF client: imports a .glb of mm-export or mm-render --mesh, prints its shape keys
# (the morph targets, named from mesh.extras.targetNames) and vertex count, sets one shape key, and renders a
# frame with mm-render's camera (Cycles on the CPU: no GPU or display needed).
#   blender -b --factory-startup --python-exit-code 1 --python blender-check.py -- --model F.glb --output OUT.png --width W
#       --height H --focal F --translation X,Y,Z --rotation P,Y,R [--principal X,Y] [--target NAME]
#       [--weight W] [--samples N]
# Frames: the importer turns glTF's +Y up into Blender's +Z up (x, y, z) -> (x, -z, y); the camera of
# mm-render sits at the origin of its own frame looking down -z with +y up, as a Blender camera does, and the
# model is at p_camera = R p + t (R = Rz(roll) Ry(yaw) Rx(pitch), t in mm), so the camera's world matrix is
# C [R^T | -R^T t / 1000] with C the axis change.
import argparse
import array
import json
import math
import struct
import sys
import time

import bpy
import numpy
from mathutils import Matrix, Vector

# Debian 12's Blender 3.4 glTF importer still uses numpy.bool, which its numpy (1.24) no longer has: the alias
# back, so that the shipped importer runs unchanged.
if "bool" not in numpy.__dict__:
    numpy.bool = bool


def parse():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="blender-check")
    p.add_argument("--model", required=True)
    p.add_argument("--output", required=True)
    p.add_argument("--width", type=int, required=True)
    p.add_argument("--height", type=int, required=True)
    p.add_argument("--focal", type=float, required=True)
    p.add_argument("--translation", required=True)
    p.add_argument("--rotation", required=True)
    p.add_argument("--principal", default="0,0")
    p.add_argument("--target", default="")
    p.add_argument("--weight", type=float, default=1.0)
    p.add_argument("--samples", type=int, default=16)
    return p.parse_args(argv)


def triple(text):
    v = [float(x) for x in text.split(",")]
    if len(v) != len(text.split(",")) or len(v) not in (2, 3):
        raise SystemExit(f"blender-check: expected x,y(,z), found {text!r}")
    return v


def rotation_matrix(pitch, yaw, roll):
    return (Matrix.Rotation(roll, 3, "Z") @ Matrix.Rotation(yaw, 3, "Y") @ Matrix.Rotation(pitch, 3, "X"))


def place_camera(a):
    pitch, yaw, roll = (math.radians(x) for x in triple(a.rotation))
    t = [x / 1000.0 for x in triple(a.translation)]
    r_t = rotation_matrix(pitch, yaw, roll).transposed()
    centre = -(r_t @ Vector(t))
    axes = Matrix(((1, 0, 0), (0, 0, -1), (0, 1, 0)))  # glTF +Y up -> Blender +Z up
    world = (axes @ r_t).to_4x4()
    world.translation = axes @ centre
    data = bpy.data.cameras.new("mm-render camera")
    data.sensor_fit = "HORIZONTAL" if a.width >= a.height else "VERTICAL"
    data.sensor_width = data.sensor_height = 36.0
    data.lens = a.focal * 36.0 / max(a.width, a.height)
    ppx, ppy = triple(a.principal)
    data.shift_x = -ppx / max(a.width, a.height)
    data.shift_y = ppy / max(a.width, a.height)
    data.clip_start, data.clip_end = 0.01, 100.0
    camera = bpy.data.objects.new("camera", data)
    camera.matrix_world = world
    bpy.context.scene.collection.objects.link(camera)
    bpy.context.scene.camera = camera
    # mm-render's light: a parallel light from the camera (0.4) and ambient (0.6), as the world's colour.
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 0.4 * math.pi  # irradiance; a diffuse surface returns albedo / pi of it
    sun.matrix_world = world
    bpy.context.scene.collection.objects.link(sun)
    world_data = bpy.data.worlds.new("ambient")
    world_data.use_nodes = True
    world_data.node_tree.nodes["Background"].inputs["Color"].default_value = (0.6, 0.6, 0.6, 1.0)
    bpy.context.scene.world = world_data


def glb_expectations(path):
    """The file's own morph target names and the number of vertices its triangles use (what Blender keeps)."""
    with open(path, "rb") as f:
        data = f.read()
    magic, _, _ = struct.unpack_from("<III", data, 0)
    json_length, _ = struct.unpack_from("<II", data, 12)
    if magic != 0x46546C67:
        raise SystemExit(f"blender-check: {path}: not a GLB file")
    doc = json.loads(data[20:20 + json_length])
    bin_start = 20 + json_length + 8
    names, used = [], set()
    for mesh in doc["meshes"]:
        names += mesh.get("extras", {}).get("targetNames", [])
        for primitive in mesh["primitives"]:
            accessor = doc["accessors"][primitive["indices"]]
            view = doc["bufferViews"][accessor["bufferView"]]
            start = bin_start + view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
            kind = {5121: "B", 5123: "H", 5125: "I"}[accessor["componentType"]]
            indices = array.array(kind)
            indices.frombytes(data[start:start + accessor["count"] * indices.itemsize])
            used |= set(indices)
    return names, len(used)


def main():
    a = parse()
    expected_names, expected_vertices = glb_expectations(a.model)
    started = time.time()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=a.model)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    if not meshes:
        raise SystemExit(f"blender-check: {a.model}: no mesh imported")
    for o in meshes:
        keys = o.data.shape_keys.key_blocks if o.data.shape_keys else []
        names = [k.name for k in keys if k.name != "Basis"]
        print(f"blender-check: object {o.name}: {len(o.data.vertices)} vertices, {len(o.data.polygons)} faces, "
              f"{len(names)} shape keys: {', '.join(names)}")
        if names != expected_names or len(o.data.vertices) != expected_vertices:
            raise SystemExit(f"blender-check: expected the file's {len(expected_names)} target names as shape keys and "
                             f"{expected_vertices} vertices (those the triangles use)")
        print(f"blender-check: the shape keys are the file's targetNames; {expected_vertices} vertices = those its "
              f"triangles use")
        if a.target:
            if a.target not in names:
                raise SystemExit(f"blender-check: no shape key {a.target!r} in {a.model}")
            keys[a.target].value = a.weight
            print(f"blender-check: shape key {a.target!r} set to {a.weight}")
    place_camera(a)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = a.samples
    scene.cycles.use_denoising = False
    scene.render.film_transparent = True
    scene.render.resolution_x, scene.render.resolution_y = a.width, a.height
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    scene.render.filepath = a.output
    bpy.ops.render.render(write_still=True)
    print(f"blender-check: rendered {a.output} ({a.width} x {a.height}, Cycles CPU, {a.samples} samples) "
          f"in {time.time() - started:.1f} s (Blender {bpy.app.version_string})")


main()
