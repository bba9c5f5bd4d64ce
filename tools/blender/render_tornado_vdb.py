"""Import a tornadovdb VDB sequence into Blender and render a frame with Cycles.

Usage (headless):
    blender -b --factory-startup -noaudio -P tools/blender/render_tornado_vdb.py -- \
        --vdb cache/tornado.0001.vdb [--frame 1] [--up y|z] [--out render.png] \
        [--res 960x540] [--samples 32] [--density-scale 1] [--background 0.05] \
        [--camera-json camera.json] [--blend scene.blend]

What it builds: a Volume object reading the whole <prefix>.####.vdb sequence (the frame number
right before .vdb, as tornadovdb writes it), a Principled Volume material whose density comes
from the `density` grid, a camera framing the volume's bounds from the front (-Y), a sun and a
constant-colour world; then it renders --frame to --out (PNG). --up must match the cache:
tornadovdb writes Y-up by default (rotated +90 deg about X here), `--up z` caches import as-is.
--camera-json writes the camera's world-to-NDC matrix so tests can project points to pixels.
Run it inside Blender's UI too (Text editor > Run Script with sys.argv set) to get the scene.

A shot (`tornadovdb export SCENE.json --blender` writes this script with the shot in it, as
EMBEDDED_SHOT; `--shot shot.json` reads the `export --json` file):
    blender -b --factory-startup -P shot_blender.py -- [--save shot.blend] [--shot shot.json]
builds the whole shot instead: every volume sequence of the shot (Principled Volume on `density`,
its colour from `Cd` when the cache has it, the density the extinction our renderer gives it; a
volume whose Cd is radiance, the storm base from the plate, absorbs and emits Cd instead), the
camera animated frame by frame with the footage's intrinsics and motion (focal length, film back,
shift, the handheld roll and zoom), the world from the shot's sky and sun, the plate (the clean
plate when the run made it, else the footage) as the camera's background, the frame range, fps
and resolution; the film is transparent, so a render lays over the plate. --save writes the .blend; --out with --frame renders that frame too.
"""
import argparse
import glob
import json
import math
import os
import re
import sys

import bpy
from mathutils import Matrix, Vector

# `tornadovdb export --blender` puts the shot document (export --json's) here.
EMBEDDED_SHOT = None


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="render_tornado_vdb.py")
    p.add_argument("--vdb", default=None, help="any file of the sequence, e.g. cache/tornado.0001.vdb")
    p.add_argument("--shot", default=None, help="a shot document (tornadovdb export --json) to build instead")
    p.add_argument("--save", default=None, help="with a shot: save the scene as this .blend")
    p.add_argument("--frame", type=int, default=None, help="frame to render (default: the file's)")
    p.add_argument("--up", choices=["y", "z"], default="y", help="up axis the cache was written with")
    p.add_argument("--out", default=None, help="PNG to write (default render.png; with a shot, no render)")
    p.add_argument("--res", default=None, help="WIDTHxHEIGHT in pixels (default 960x540, a shot's own)")
    p.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    p.add_argument("--density-scale", type=float, default=None,
                   help="Principled Volume density (default: about 3 optical depths across the funnel)")
    p.add_argument("--background", type=float, default=0.05, help="world grey level (0 = black; not for a shot)")
    p.add_argument("--camera-json", default=None, help="write the world-to-NDC matrix here")
    p.add_argument("--blend", default=None, help="also save the scene as this .blend")
    p.add_argument("--no-extra-volumes", action="store_true",
                   help="import only --vdb's sequence (by default every other VDB sequence beside it, "
                        "e.g. the storm's deck.####.vdb, is imported too)")
    args = p.parse_args(argv)
    if args.vdb is None and args.shot is None and EMBEDDED_SHOT is None:
        p.error("give --vdb FILE (or --shot shot.json)")
    return args


def find_sequence(path):
    """Sorted (frame, path) of every file sharing the prefix of `path` (PREFIX.####.vdb)."""
    m = re.match(r"^(.*?)(\d+)\.vdb$", os.path.basename(path))
    if not m:
        raise SystemExit("error: %s has no frame number right before .vdb" % path)
    prefix, digits = m.group(1), len(m.group(2))
    folder = os.path.dirname(os.path.abspath(path))
    frames = []
    for f in glob.glob(os.path.join(folder, glob.escape(prefix) + "[0-9]" * digits + ".vdb")):
        frames.append((int(os.path.basename(f)[len(prefix):-4]), f))
    return sorted(frames)


def other_sequences(path):
    """The other PREFIX.####.vdb sequences in the folder of `path` (e.g. the storm's deck), by name."""
    m = re.match(r"^(.*?)(\d+)\.vdb$", os.path.basename(path))
    folder = os.path.dirname(os.path.abspath(path))
    found = {}
    for f in sorted(glob.glob(os.path.join(folder, "*.vdb"))):
        n = re.match(r"^(.*?)\d+\.vdb$", os.path.basename(f))
        if n and n.group(1) != m.group(1):
            found.setdefault(n.group(1), f)
    return [(prefix.rstrip("._") or "volume", find_sequence(f)) for prefix, f in sorted(found.items())]


def import_volume(seq, up, name="tornado"):
    first_frame, first_path = seq[0]
    vol = bpy.data.volumes.new(name)
    vol.filepath = first_path
    vol.is_sequence = len(seq) > 1
    # Scene frame f shows file #f (Blender numbers sequences from #1; the offset shifts that).
    vol.frame_start = first_frame
    vol.frame_offset = first_frame - 1
    vol.frame_duration = seq[-1][0] - first_frame + 1
    vol.sequence_mode = "CLIP"
    obj = bpy.data.objects.new(name, vol)
    bpy.context.scene.collection.objects.link(obj)
    if up == "y":
        obj.rotation_euler = (math.pi / 2, 0, 0)
    return obj


def grid_names(obj):
    try:
        obj.data.grids.load()
        return [g.name for g in obj.data.grids]
    except Exception:  # an unreadable file: Blender reports it at render time
        return []


def empty_material(name):
    """A new material with an empty node tree but its output: (material, nodes, links, output)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    return mat, nodes, links, nodes.new("ShaderNodeOutputMaterial")


def volume_material(scale, colour_attribute=None, name="tornado_dust"):
    mat, nodes, links, out = empty_material(name)
    vol = nodes.new("ShaderNodeVolumePrincipled")
    vol.inputs["Color"].default_value = (0.62, 0.58, 0.52, 1)
    vol.inputs["Density"].default_value = scale
    vol.inputs["Density Attribute"].default_value = "density"
    vol.inputs["Anisotropy"].default_value = 0.3
    if colour_attribute:  # Cd: the footage's colour projected around the spine (linear RGB)
        vol.inputs["Color Attribute"].default_value = colour_attribute
        vol.inputs["Color"].default_value = (1, 1, 1, 1)
    links.new(vol.outputs["Volume"], out.inputs["Volume"])
    return mat


def radiance_material(extinction, name):
    """A volume whose Cd is the radiance it shows (the Cd grid's colour_role radiance: the storm base
    as the footage shows it): it absorbs at the extinction our renderer gives it and emits Cd at
    the same rate, so where it is opaque it shows Cd whatever the lights, and it shadows the rest."""
    mat, nodes, links, out = empty_material(name)
    density = nodes.new("ShaderNodeAttribute")
    density.attribute_name = "density"
    colour = nodes.new("ShaderNodeAttribute")
    colour.attribute_name = "Cd"
    sigma = nodes.new("ShaderNodeMath")
    sigma.operation = "MULTIPLY"
    sigma.inputs[1].default_value = extinction
    links.new(density.outputs["Fac"], sigma.inputs[0])
    absorb = nodes.new("ShaderNodeVolumeAbsorption")
    absorb.inputs["Color"].default_value = (0, 0, 0, 1)
    links.new(sigma.outputs["Value"], absorb.inputs["Density"])
    emit = nodes.new("ShaderNodeEmission")
    links.new(colour.outputs["Color"], emit.inputs["Color"])
    links.new(sigma.outputs["Value"], emit.inputs["Strength"])
    add = nodes.new("ShaderNodeAddShader")
    links.new(absorb.outputs["Volume"], add.inputs[0])
    links.new(emit.outputs["Emission"], add.inputs[1])
    links.new(add.outputs["Shader"], out.inputs["Volume"])
    return mat


def world_bounds(obj):
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    pts = [ev.matrix_world @ Vector(c) for c in ev.bound_box]
    lo = Vector((min(p.x for p in pts), min(p.y for p in pts), min(p.z for p in pts)))
    hi = Vector((max(p.x for p in pts), max(p.y for p in pts), max(p.z for p in pts)))
    return lo, hi


def frame_camera(scene, lo, hi, width, height):
    cam_data = bpy.data.cameras.new("camera")
    cam_data.lens_unit = "FOV"
    cam_data.angle = math.radians(40)
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    centre, size = (lo + hi) / 2, hi - lo
    aspect = width / height
    # Fit the front view (X across, Z up) of the bounds with a 15 % margin.
    half_v = 0.5 * max(size.z, size.x / aspect) * 1.15
    vfov = 2 * math.atan(math.tan(cam_data.angle / 2) / max(aspect, 1.0)) if aspect >= 1 else cam_data.angle
    dist = half_v / math.tan(vfov / 2) + 0.5 * size.y
    cam.location = (centre.x, centre.y - dist, centre.z)
    cam.rotation_euler = (math.pi / 2, 0, 0)  # looks along +Y, Z up
    cam_data.clip_end = dist * 4 + size.length
    return cam


def add_sun(scene):
    sun_data = bpy.data.lights.new("sun", "SUN")
    sun_data.energy = 4.0
    sun = bpy.data.objects.new("sun", sun_data)
    sun.rotation_euler = (math.radians(50), 0, math.radians(-35))
    scene.collection.objects.link(sun)


def cycles_settings(scene, samples, width, height):
    """Cycles on the CPU at the given size, its volume stepping as our tests render it."""
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.volume_step_rate = 2.0
    scene.cycles.volume_max_steps = 256
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100


def setup_render(scene, args, width, height):
    cycles_settings(scene, args.samples, width, height)
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = os.path.abspath(args.out)
    world = bpy.data.worlds.new("sky")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (args.background, args.background, args.background * 1.1, 1)
    scene.world = world
    scene.view_settings.view_transform = "Standard"


def write_camera_json(path, scene, cam, width, height):
    dg = bpy.context.evaluated_depsgraph_get()
    proj = cam.calc_matrix_camera(dg, x=width, y=height, scale_x=1, scale_y=1)
    m = proj @ cam.matrix_world.inverted()
    with open(path, "w") as f:
        json.dump({"world_to_ndc": [list(row) for row in m], "width": width, "height": height}, f, indent=1)


# ---- a whole shot (tornadovdb export) -------------------------------------------------------

def shot_world(scene, sky, sun, up):
    """The sky as the world's light and background (zenith over horizon), and the sun."""
    world = bpy.data.worlds.new("sky")
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    bg = nodes["Background"]
    coord = nodes.new("ShaderNodeTexCoord")
    split = nodes.new("ShaderNodeSeparateXYZ")
    mix = nodes.new("ShaderNodeMixRGB")
    links.new(coord.outputs["Generated"], split.inputs["Vector"])
    clamp = nodes.new("ShaderNodeClamp")  # the elevation's sine, 0 at the horizon, 1 straight up
    links.new(split.outputs["Z"], clamp.inputs["Value"])
    links.new(clamp.outputs["Result"], mix.inputs["Fac"])
    mix.inputs["Color1"].default_value = tuple(sky["horizon"]) + (1,)
    mix.inputs["Color2"].default_value = tuple(sky["zenith"]) + (1,)
    links.new(mix.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 1.0
    scene.world = world
    d = Vector(sun["direction_to_sun"])
    if up == "y":
        d = Vector((d.x, -d.z, d.y))
    light = bpy.data.lights.new("sun", "SUN")
    light.energy = float(sun["intensity"])
    light.color = tuple(sun["colour"])
    obj = bpy.data.objects.new("sun", light)
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = (-d).to_track_quat("-Z", "Y")  # light travels away from the sun
    scene.collection.objects.link(obj)
    return obj


def shot_camera(scene, shot):
    """The camera, keyed at every frame: its pose, focal length and shift as the render saw the frame."""
    data = bpy.data.cameras.new("camera")
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width, data.sensor_height = shot["aperture_mm"]
    data.clip_start, data.clip_end = 0.5, 1e5
    cam = bpy.data.objects.new("camera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    # Our Y-up files stand upright in Blender turned +90 deg about X, and the camera with them.
    to_blender = Matrix.Rotation(math.pi / 2, 4, "X") if shot["up_axis"] == "y" else Matrix.Identity(4)
    w, h = shot["resolution"]
    largest = max(w, h)
    for c in shot["cameras"]:
        f = c["frame"]
        cam.matrix_world = to_blender @ Matrix(c["camera_to_world"])
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
        data.lens = c["focal_mm"]
        # Blender's shift is in units of the image's larger side; the shot's, of its width.
        data.shift_x = c["shift"][0] * w / largest
        data.shift_y = c["shift"][1] * w / largest
        for key in ("lens", "shift_x", "shift_y"):
            data.keyframe_insert(key, frame=f)
    if cam.animation_data and cam.animation_data.action:
        for fc in cam.animation_data.action.fcurves:
            for k in fc.keyframe_points:
                k.interpolation = "LINEAR"
    return cam


def shot_plate(cam, plate):
    """The plate as the camera's background, frame for frame: the clean plate (the footage without
    its funnel, linear EXRs) when the run made one for every frame, else the footage."""
    data = cam.data
    data.show_background_images = True
    bg = data.background_images.new()
    path = plate["path"]
    if plate["kind"] == "movie":
        bg.source = "MOVIE_CLIP"
        bg.clip = bpy.data.movieclips.load(path)
        bg.clip.frame_start = plate.get("first_frame", 1)
    else:
        first = re.sub(r"#+", lambda m: "%0*d" % (len(m.group(0)), plate.get("first_frame", 1)), path)
        first = re.sub(r"%0(\d+)d", lambda m: "%0*d" % (int(m.group(1)), plate.get("first_frame", 1)), first)
        img = bpy.data.images.load(first)
        img.source = "SEQUENCE"
        bg.image = img
        bg.image_user.frame_start = plate.get("first_frame", 1)
        bg.image_user.frame_duration = 1 << 20
    bg.alpha = 1.0
    bg.frame_method = "FIT"
    return bg


def build_shot(shot, args):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    lo, hi = shot["frame_range"]
    scene.frame_start, scene.frame_end = lo, hi
    scene.render.fps = max(1, int(round(shot["fps"])))
    scene.render.fps_base = scene.render.fps / shot["fps"]
    up = shot["up_axis"]
    imported = []
    for v in shot["volumes"]:
        first = re.sub(r"#+", lambda m: "%0*d" % (len(m.group(0)), lo), v["pattern"])
        obj = import_volume(find_sequence(first), up, v["name"])
        colour = "Cd" if "Cd" in v["grids"] else None
        if colour and colour in v.get("radiance_grids", []):
            mat = radiance_material(v["extinction_per_unit_density"], v["name"] + "_plate")
        else:
            mat = volume_material(v["extinction_per_unit_density"], colour, v["name"] + "_dust")
        obj.data.materials.append(mat)
        imported.append(v["name"])
    print("render_tornado_vdb: volumes " + ", ".join(imported))
    cam = shot_camera(scene, shot)
    shot_world(scene, shot["sky"], shot["sun"], up)
    if "plate" in shot:
        shot_plate(cam, shot["plate"])
    w, h = (int(v) for v in args.res.lower().split("x")) if args.res else shot["resolution"]
    cycles_settings(scene, args.samples, w, h)
    scene.render.film_transparent = True
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    scene.view_settings.view_transform = "Standard"
    frame = args.frame if args.frame is not None else lo
    scene.frame_set(frame)
    if args.save:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.save))
        print("render_tornado_vdb: saved " + os.path.abspath(args.save))
    if args.out:
        scene.render.filepath = os.path.abspath(args.out)
        bpy.ops.render.render(write_still=True)
        print("render_tornado_vdb: frame %d -> %s" % (frame, scene.render.filepath))


def main():
    args = parse_args()
    if args.shot:
        with open(args.shot) as f:
            build_shot(json.load(f), args)
        return
    if args.vdb is None:
        build_shot(json.loads(EMBEDDED_SHOT), args)
        return
    args.out = args.out or "render.png"
    args.res = args.res or "960x540"
    width, height = (int(v) for v in args.res.lower().split("x"))
    seq = find_sequence(args.vdb)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    frame = args.frame if args.frame is not None else int(re.search(r"(\d+)\.vdb$", args.vdb).group(1))
    scene.frame_start, scene.frame_end = seq[0][0], seq[-1][0]
    scene.frame_set(frame)
    obj = import_volume(seq, args.up)
    lo, hi = world_bounds(obj)
    # Principled Volume density multiplies the grid: ~3 optical depths across a tenth of the width.
    scale = args.density_scale if args.density_scale else 3.0 / max(0.1 * (hi.x - lo.x), 1e-3)
    obj.data.materials.append(volume_material(scale, "Cd" if "Cd" in grid_names(obj) else None))
    imported = ["tornado"]
    if not args.no_extra_volumes:
        # Volumes of their own (the storm's deck): their density is in the funnel cache's physical
        # units (tornadovdb's extinction ~1.45 per metre at density 1), so no per-shot scale.
        for name, other in other_sequences(args.vdb):
            o = import_volume(other, args.up, name)
            o.data.materials.append(volume_material(1.45, "Cd" if "Cd" in grid_names(o) else None, name + "_cloud"))
            imported.append(name)
    print("render_tornado_vdb: volumes " + ", ".join(imported))
    cam = frame_camera(scene, lo, hi, width, height)
    add_sun(scene)
    setup_render(scene, args, width, height)
    if args.camera_json:
        write_camera_json(args.camera_json, scene, cam, width, height)
    if args.blend:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.blend))
    bpy.ops.render.render(write_still=True)
    print("render_tornado_vdb: frame %d of %d files, bounds %s..%s, density %.3g -> %s"
          % (frame, len(seq), tuple(round(v, 1) for v in lo), tuple(round(v, 1) for v in hi), scale,
             scene.render.filepath))


if __name__ == "__main__":
    main()
