"""The only module that imports bpy: scene descriptions in, numpy arrays out.

:class:`Renderer` builds one scene (ground, optional backdrop, dressed persons) from a
description made by :mod:`datagen.sampling` and meshes from :mod:`datagen.bodies`, renders
each view with Cycles on the CPU, and returns the photos and the light-independent passes
as numpy arrays. The passes come from a view's first render; later photos of the view
change only the world light. Between scenes every datablock the scene made is removed and
orphans are purged, so memory stays flat over many scenes.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from pathlib import Path

import bpy
import mathutils
import numpy as np

from datagen.bodies import PersonMesh
from datagen.config import RenderSettings
from datagen.tonemap import tonemap_photo
from relief.exr import read_exr

# Depth beyond this is "no surface" (Cycles writes 1e10 for the world).
FAR_DEPTH = 1e9
PART_MATERIALS = ("skin", "eyes", "top", "bottom", "shoes", "skirt", "hair")


class Renderer:
    """A Blender session configured once; :meth:`render_scene` per scene."""

    def __init__(self, settings: RenderSettings, *, threads: int = 0):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self.settings = settings
        self.scene = bpy.context.scene
        self._tmp = Path(tempfile.mkdtemp(prefix="datagen-render-"))
        self._configure(threads)
        self._images: dict[str, bpy.types.Image] = {}
        self.versions = {"blender": bpy.app.version_string}

    # -- configuration ---------------------------------------------------------------
    def _configure(self, threads: int) -> None:
        s, r = self.settings, self.scene.render
        self.scene.render.engine = "CYCLES"
        cycles = self.scene.cycles
        cycles.device = "CPU"
        cycles.samples = s.samples
        cycles.use_adaptive_sampling = True
        cycles.adaptive_threshold = s.adaptive_threshold
        cycles.adaptive_min_samples = s.adaptive_min_samples
        cycles.use_denoising = s.denoise
        cycles.denoiser = "OPENIMAGEDENOISE"
        cycles.denoising_prefilter = s.denoise_prefilter
        cycles.denoising_input_passes = "RGB_ALBEDO_NORMAL"
        cycles.max_bounces = s.max_bounces
        cycles.diffuse_bounces = s.diffuse_bounces
        cycles.glossy_bounces = s.glossy_bounces
        cycles.transmission_bounces = s.transmission_bounces
        cycles.transparent_max_bounces = s.transparent_bounces
        cycles.volume_bounces = 0
        cycles.caustics_reflective = False
        cycles.caustics_refractive = False
        cycles.sample_clamp_direct = 0.0
        cycles.sample_clamp_indirect = s.clamp_indirect
        cycles.pixel_filter_type = "BLACKMAN_HARRIS"
        cycles.filter_width = s.filter_width
        cycles.use_animated_seed = False
        r.resolution_x = r.resolution_y = s.resolution
        r.resolution_percentage = 100
        r.pixel_aspect_x = r.pixel_aspect_y = 1.0
        r.film_transparent = False
        r.use_persistent_data = True
        r.threads_mode = "FIXED" if threads else "AUTO"
        if threads:
            r.threads = threads
        self.scene.view_settings.view_transform = "Standard"
        self.scene.view_settings.look = "None"
        self.scene.view_settings.exposure = 0.0
        settings = r.image_settings
        settings.media_type = "MULTI_LAYER_IMAGE"
        settings.color_depth = "32"
        settings.exr_codec = "ZIP"
        layer = self.scene.view_layers[0]
        layer.use_pass_z = True
        layer.use_pass_normal = True
        layer.use_pass_diffuse_color = True
        layer.use_pass_object_index = True

    # -- one scene -------------------------------------------------------------------
    def render_scene(self, desc: dict, people: list[PersonMesh], lights: dict[str, dict], light_files: dict[str, str]):
        """Yield one dict of arrays per view of the scene; the scene is removed afterwards.

        Args:
            desc: the scene description (datagen.sampling.sample_scene).
            people: the persons' meshes, in the description's order (mask id = index + 1).
            lights: manifest entries by id; light_files: id -> verified HDRI file path.
        Yields:
            ``{"photos": [(H, W, 3) uint8], "depth": (H, W) float32 m (inf = none),
            "normals": (H, W, 3) float16 camera frame, "albedo": (H, W, 3) float16,
            "mask": (H, W) uint8, "K": 3x3, "cam_to_world": 4x4}``.
        """
        made: list = []
        try:
            self._build(desc, people, made)
            centre, radius = _bounding_sphere(people)
            for view_index, view in enumerate(desc["views"]):
                yield self._render_view(desc, view_index, view, centre, radius, lights, light_files, made)
        finally:
            self._clear(made)

    def _build(self, desc: dict, people: list[PersonMesh], made: list) -> None:
        ground = _plane("ground", 80.0, made)
        ground.data.materials.append(_material("ground", desc["ground"]["albedo"], desc["ground"]["roughness"], made))
        if desc.get("backdrop"):
            wall = _plane("backdrop", 30.0, made)
            angle = math.radians(desc["backdrop"]["azimuth_deg"])
            d = desc["backdrop"]["distance_m"]
            wall.rotation_euler = (math.pi / 2, 0.0, angle)
            wall.location = (-d * math.sin(angle), d * math.cos(angle), 0.0)
            wall.data.materials.append(_material("backdrop", desc["backdrop"]["albedo"], 0.9, made))
        for index, (spec, person) in enumerate(zip(desc["persons"], people), start=1):
            look = spec["appearance"]
            colours = {
                "skin": (look["skin"], 0.55), "eyes": ([0.55, 0.5, 0.45], 0.2),
                "top": (look["top"], look["cloth_roughness"]), "bottom": (look["bottom"], look["cloth_roughness"]),
                "shoes": ([c * 0.3 for c in look["bottom"]], 0.6), "skirt": (look["skirt"], look["cloth_roughness"]),
                "hair": (look["hair"], 0.45),
            }
            for part, faces in person.parts.items():
                if not len(faces):
                    continue
                colour, roughness = colours[part]
                material = _material(f"p{index}-{part}", colour, roughness, made, skin=part == "skin")
                _mesh_object(f"p{index}-{part}", person.vertices, faces, material, index, made)

    def _render_view(self, desc, view_index, view, centre, radius, lights, light_files, made) -> dict:
        camera = self._camera(view, centre, radius, made)
        out: dict = {"photos": []}
        for photo_index, photo in enumerate(view["photos"]):
            self._set_world(lights[photo["illumination"]], photo, light_files, made)
            self.scene.cycles.seed = (desc["render_seed"] + 1009 * view_index + 31 * photo_index) % (2**31)
            passes = self._render()
            if photo_index == 0:
                out.update(self._data_passes(passes, camera))
            out["photos"].append(tonemap_photo(passes["combined"], key=photo["exposure_key"]))
        out["K"], out["cam_to_world"] = _intrinsics(camera, self.settings.resolution), _cam_to_world_cv(camera)
        return out

    def _render(self) -> dict[str, np.ndarray]:
        path = self._tmp / "render.exr"
        self.scene.render.filepath = str(path)
        with _quiet_stdout():
            bpy.ops.render.render(write_still=True)
        channels, _ = read_exr(path)
        return _split_passes(channels)

    def _data_passes(self, passes: dict, camera) -> dict:
        depth = passes["depth"].astype(np.float32)
        none = depth >= FAR_DEPTH
        depth[none] = np.inf
        rotation = np.array(camera.matrix_world.to_3x3()) @ np.diag([1.0, -1.0, -1.0])  # OpenCV axes
        normals = passes["normal"] @ rotation  # world -> camera: n_cam = R^T n_world
        length = np.linalg.norm(normals, axis=-1, keepdims=True)
        normals = np.where(length > 1e-6, normals / np.maximum(length, 1e-6), 0.0)
        normals[none] = 0.0
        return {
            "depth": depth,
            "normals": normals.astype(np.float16),
            "albedo": passes["albedo"].astype(np.float16),
            "mask": np.rint(passes["index"]).astype(np.uint8),
        }

    def _camera(self, view: dict, centre: np.ndarray, radius: float, made: list):
        data = bpy.data.cameras.new("camera")
        made.append(data)
        data.lens = view["focal_mm"]
        data.sensor_width = view["sensor_mm"]
        data.sensor_fit = "HORIZONTAL"
        data.clip_start = 0.05
        data.clip_end = 500.0
        camera = bpy.data.objects.new("camera", data)
        made.append(camera)
        self.scene.collection.objects.link(camera)
        half_fov = math.atan(view["sensor_mm"] / 2 / view["focal_mm"])
        distance = radius * view["margin"] / math.sin(half_fov)
        az, el = math.radians(view["azimuth_deg"]), math.radians(view["elevation_deg"])
        target = centre + np.array(view["look_at_jitter"]) * radius
        position = target + distance * np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
        position[2] = max(position[2], 0.15)  # never below the ground
        direction = mathutils.Vector(target - position)
        rotation = direction.to_track_quat("-Z", "Y").to_matrix().to_4x4()
        roll = mathutils.Matrix.Rotation(math.radians(view["roll_deg"]), 4, "Z")
        camera.matrix_world = mathutils.Matrix.Translation(mathutils.Vector(position)) @ rotation @ roll
        self.scene.camera = camera
        bpy.context.view_layer.update()
        return camera

    def _set_world(self, entry: dict, photo: dict, light_files: dict, made: list) -> None:
        world = bpy.data.worlds.new(f"world-{entry['id']}")
        made.append(world)
        nodes, links = world.node_tree.nodes, world.node_tree.links
        nodes.clear()
        output = nodes.new("ShaderNodeOutputWorld")
        background = nodes.new("ShaderNodeBackground")
        params = entry["params"]
        background.inputs["Strength"].default_value = params.get("strength", 1.0) * photo["strength"]
        rotation = math.radians(photo["rotation_deg"])
        if entry["kind"] == "hdri_file":
            image = self._images.get(entry["id"])
            if image is None:
                image = bpy.data.images.load(light_files[entry["id"]], check_existing=True)
                self._images[entry["id"]] = image
            texture = nodes.new("ShaderNodeTexEnvironment")
            texture.image = image
            coords = nodes.new("ShaderNodeTexCoord")
            mapping = nodes.new("ShaderNodeMapping")
            mapping.inputs["Rotation"].default_value = (0.0, 0.0, rotation)
            links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
            links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
            links.new(texture.outputs["Color"], background.inputs["Color"])
        elif entry["kind"] == "sky":
            sky = nodes.new("ShaderNodeTexSky")
            sky.sky_type = params["sky_type"]
            sky.sun_elevation = math.radians(params["sun_elevation_deg"])
            sky.sun_rotation = rotation
            for name in ("air_density", "aerosol_density", "ozone_density"):
                if name in params:
                    setattr(sky, name, params[name])
            links.new(sky.outputs["Color"], background.inputs["Color"])
        else:  # overcast: CIE overcast luminance (1 + 2 sin(elevation)) / 3 times the zenith value
            coords = nodes.new("ShaderNodeTexCoord")
            split = nodes.new("ShaderNodeSeparateXYZ")
            clamp = nodes.new("ShaderNodeMath")
            clamp.operation = "MAXIMUM"
            clamp.inputs[1].default_value = 0.0
            ramp = nodes.new("ShaderNodeMath")
            ramp.operation = "MULTIPLY_ADD"
            ramp.inputs[1].default_value = 2.0 / 3.0
            ramp.inputs[2].default_value = 1.0 / 3.0
            tint = nodes.new("ShaderNodeMixRGB")
            tint.blend_type = "MULTIPLY"
            tint.inputs["Fac"].default_value = 1.0
            tint.inputs["Color2"].default_value = (*params["tint"], 1.0)
            links.new(coords.outputs["Generated"], split.inputs["Vector"])
            links.new(split.outputs["Z"], clamp.inputs[0])
            links.new(clamp.outputs["Value"], ramp.inputs[0])
            links.new(ramp.outputs["Value"], tint.inputs["Color1"])
            links.new(tint.outputs["Color"], background.inputs["Color"])
            background.inputs["Strength"].default_value *= params["zenith_radiance"]
        links.new(background.outputs["Background"], output.inputs["Surface"])
        self.scene.world = world

    def _clear(self, made: list) -> None:
        """Remove everything the scene made, then purge orphans (meshes, materials, images)."""
        self.scene.world = None
        alive = [block for block in made if block is not None and block.name in _collection_of(block)]
        bpy.data.batch_remove(alive)
        bpy.data.batch_remove(list(self._images.values()))
        self._images.clear()
        bpy.data.orphans_purge(do_local_ids=True, do_linked_ids=True, do_recursive=True)
        made.clear()


@contextlib.contextmanager
def _quiet_stdout():
    """Silence Blender's per-render log lines, which it writes to file descriptor 1 from C."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _collection_of(block):
    return {
        bpy.types.Object: bpy.data.objects, bpy.types.Mesh: bpy.data.meshes, bpy.types.Material: bpy.data.materials,
        bpy.types.World: bpy.data.worlds, bpy.types.Camera: bpy.data.cameras,
    }.get(type(block), bpy.data.objects)


def _plane(name: str, size: float, made: list):
    half = size / 2
    return _mesh_object(name, np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], np.float32),
                        np.array([[0, 1, 2], [0, 2, 3]], np.int32), None, 0, made)


def _mesh_object(name: str, vertices: np.ndarray, faces: np.ndarray, material, pass_index: int, made: list):
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, np.int64)
    remap[used] = np.arange(len(used))
    verts, tris = vertices[used], remap[faces]
    mesh = bpy.data.meshes.new(name)
    made.append(mesh)
    mesh.vertices.add(len(verts))
    mesh.vertices.foreach_set("co", verts.astype(np.float32).ravel())
    mesh.loops.add(tris.size)
    mesh.loops.foreach_set("vertex_index", tris.astype(np.int32).ravel())
    mesh.polygons.add(len(tris))
    mesh.polygons.foreach_set("loop_start", np.arange(0, tris.size, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(tris), 3, np.int32))
    mesh.polygons.foreach_set("use_smooth", np.ones(len(tris), bool))
    mesh.update(calc_edges=True)
    mesh.validate(verbose=False)
    obj = bpy.data.objects.new(name, mesh)
    made.append(obj)
    obj.pass_index = pass_index
    if material is not None:
        mesh.materials.append(material)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _material(name: str, colour, roughness: float, made: list, *, skin: bool = False):
    material = bpy.data.materials.new(name)
    made.append(material)
    bsdf = material.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    if skin:  # a little subsurface scattering keeps skin from looking like plastic
        bsdf.inputs["Subsurface Weight"].default_value = 0.15
        bsdf.inputs["Subsurface Radius"].default_value = (1.0, 0.35, 0.2)
        bsdf.inputs["Subsurface Scale"].default_value = 0.01
    return material


def _split_passes(channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Blender's multi-layer channels (RGB(A) grouped by OpenEXR) -> named float32 arrays."""
    normal = np.stack([channels[f"ViewLayer.Normal.{c}"] for c in "XYZ"], axis=-1)
    return {
        "combined": channels["ViewLayer.Combined"][..., :3].astype(np.float32),
        "depth": channels["ViewLayer.Depth.Z"],
        "normal": normal.astype(np.float32),
        "albedo": channels["ViewLayer.Diffuse Color"][..., :3].astype(np.float32),
        "index": channels["ViewLayer.Object Index.X"],
    }


def _bounding_sphere(people: list[PersonMesh]) -> tuple[np.ndarray, float]:
    points = np.concatenate([p.vertices for p in people])
    low, high = points.min(axis=0), points.max(axis=0)
    centre = (low + high) / 2
    return centre, float(np.linalg.norm(points - centre, axis=1).max())


def _intrinsics(camera, resolution: int) -> list[list[float]]:
    """OpenCV K (top-left pixel centre at (0, 0)) of a square render with horizontal fit."""
    f = camera.data.lens / camera.data.sensor_width * resolution
    c = resolution / 2 - 0.5
    return [[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]]


def _cam_to_world_cv(camera) -> list[list[float]]:
    """Camera-to-world with OpenCV camera axes (x right, y down, z forward)."""
    matrix = np.array(camera.matrix_world) @ np.diag([1.0, -1.0, -1.0, 1.0])
    return matrix.tolist()
