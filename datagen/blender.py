"""The only module that imports bpy: a scene description and meshes in, numpy arrays out.

:meth:`Renderer.render` builds one scene (ground, optional backdrop, dressed persons) from a
framed :class:`datagen.scene.Scene` and meshes from :mod:`datagen.bodies`, renders each view
with Cycles on the CPU, and returns the photos and the light-independent passes as numpy
arrays. It decides nothing: materials, cameras and lights all come from the description.
The passes come from a view's first render; later photos of the view change only the world
light. Between scenes every datablock the scene made is removed and
orphans are purged, so memory stays flat over many scenes.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Iterator

import bpy
import mathutils
import numpy as np

from datagen.bodies import PersonMesh
from datagen.config import RenderSettings
from datagen.scene import Camera, Light, Material, PhotoLight, Print, Scene, View
from datagen.tonemap import tonemap_photo
from relief.exr import read_exr

# Depth beyond this is "no surface" (Cycles writes 1e10 for the world).
FAR_DEPTH = 1e9


class Renderer:
    """A Blender session configured once; :meth:`render` per scene."""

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
    def render(self, scene: Scene, people: list[PersonMesh]) -> Iterator[dict]:
        """Yield the pixels of each view of a framed scene description; the scene is removed afterwards.

        Args:
            scene: a description whose views have cameras (:func:`datagen.cameras.frame_views`)
                at this renderer's resolution.
            people: the persons' meshes, in the description's order (mask id = index + 1).
        Yields:
            ``{"photos": [(H, W, 3) uint8], "depth": (H, W) float32 m (inf = none),
            "normals": (H, W, 3) float16 camera frame (OpenCV axes), "albedo": (H, W, 3)
            float16, "mask": (H, W) uint8}``.
        """
        made: list = []
        try:
            self._build(scene, people, made)
            for view_index, view in enumerate(scene.views):
                yield self._render_view(scene, view_index, view, made)
        finally:
            self._clear(made)

    def _build(self, scene: Scene, people: list[PersonMesh], made: list) -> None:
        ground = _plane("ground", scene.ground.size_m, made)
        ground.data.materials.append(_material("ground", scene.ground.material, made))
        if scene.backdrop is not None:
            backdrop = scene.backdrop
            wall = _plane("backdrop", backdrop.size_m, made)
            angle = math.radians(backdrop.azimuth_deg)
            wall.rotation_euler = (math.pi / 2, 0.0, angle)
            wall.location = (-backdrop.distance_m * math.sin(angle), backdrop.distance_m * math.cos(angle), 0.0)
            wall.data.materials.append(_material("backdrop", backdrop.material, made))
            if backdrop.corner_side:
                _mesh_object("corner", *_corner_wall(backdrop), _material("corner", backdrop.material, made), 0, made)
        for index, prop in enumerate(scene.props):
            _mesh_object(f"prop{index}", *_prop_mesh(prop), _material(f"prop{index}", prop.material, made), 0, made)
        materials = {}
        for index, (spec, person) in enumerate(zip(scene.persons, people), start=1):
            for part, (vertices, faces) in person.parts.items():
                if len(faces):
                    material = _material(f"p{index}-{part}", spec.materials[part], made,
                                         chest=person.chest if part == "top" else None)
                    materials[index, part] = material
                    _mesh_object(f"p{index}-{part}", vertices, faces, material, index, made)
        for number, bystander in enumerate(scene.bystanders):
            # The same meshes and materials placed by the object's transform, so that its
            # shading (object coordinates) and prints stay where they were; id 0: no mask.
            index = bystander.source + 1
            centre = np.array([*scene.persons[bystander.source].position_m, 0.0])
            turn = math.radians(bystander.yaw_deg)
            rotation = np.array([[math.cos(turn), -math.sin(turn), 0.0], [math.sin(turn), math.cos(turn), 0.0],
                                 [0.0, 0.0, 1.0]])
            transform = np.eye(4)
            transform[:3, :3] = rotation
            transform[:3, 3] = centre - rotation @ centre + np.array([*bystander.offset_m, 0.0])
            for part, (vertices, faces) in people[bystander.source].parts.items():
                if len(faces):
                    obj = _mesh_object(f"b{number}-{part}", vertices, faces, materials[index, part], 0, made)
                    obj.matrix_world = mathutils.Matrix(transform.tolist())

    def _render_view(self, scene: Scene, view_index: int, view: View, made: list) -> dict:
        if view.camera is None or view.camera.resolution != self.settings.resolution:
            raise ValueError(f"view {view_index} has no camera framed at {self.settings.resolution} px; "
                             "call datagen.cameras.frame_views first")
        camera = self._camera(view.camera, made)
        out: dict = {"photos": []}
        blurred = view.camera.blurred
        for photo_index, photo in enumerate(view.photos):
            self._set_world(photo, made)
            self.scene.cycles.seed = (scene.render_seed + 1009 * view_index + 31 * photo_index) % (2**31)
            if photo_index == 0 and blurred:
                # The targets come from a sharp pinhole render: a lens or a shaken camera
                # would blur the depth at every edge, which no relief should learn.
                self._blur(camera, view.camera, on=False)
                out.update(self._data_passes(self._render(), camera))
                self._blur(camera, view.camera, on=True)
            passes = self._render()
            if photo_index == 0 and not blurred:
                out.update(self._data_passes(passes, camera))
            out["photos"].append(tonemap_photo(passes["combined"], key=photo.exposure_key))
        self._blur(camera, view.camera, on=False)
        return out

    def _blur(self, camera, spec: Camera, *, on: bool) -> None:
        """Depth of field and motion blur of the view on or off (see :class:`datagen.scene.Camera`)."""
        camera.data.dof.use_dof = on and spec.fstop is not None
        self.scene.render.use_motion_blur = on and spec.shutter > 0 and any(spec.shake_deg)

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

    def _camera(self, spec: Camera, made: list):
        """A Blender camera with the description's lens and pose (OpenCV axes -> Blender's)."""
        data = bpy.data.cameras.new("camera")
        made.append(data)
        data.lens = spec.focal_mm
        data.sensor_width = spec.sensor_mm
        data.sensor_fit = "HORIZONTAL"
        data.clip_start, data.clip_end = spec.clip_m
        camera = bpy.data.objects.new("camera", data)
        made.append(camera)
        self.scene.collection.objects.link(camera)
        camera.matrix_world = mathutils.Matrix((np.array(spec.cam_to_world) @ np.diag([1.0, -1.0, -1.0, 1.0])).tolist())
        if spec.fstop is not None:
            data.dof.focus_distance, data.dof.aperture_fstop = spec.focus_m, spec.fstop
        if spec.shutter > 0 and any(spec.shake_deg):
            self._shake(camera, spec, made)
        self.scene.camera = camera
        bpy.context.view_layer.update()
        return camera

    def _shake(self, camera, spec: Camera, made: list) -> None:
        """Keyframes that turn the camera by ``shake_deg`` (pitch, yaw, about its own axes)
        from frame 1 to 2; the exposure opens at frame 1 and lasts ``shutter`` frames."""
        start = camera.matrix_world.copy()
        turn = (mathutils.Matrix.Rotation(math.radians(spec.shake_deg[0]), 4, "X")
                @ mathutils.Matrix.Rotation(math.radians(spec.shake_deg[1]), 4, "Y"))
        for frame, matrix in ((1, start), (2, start @ turn)):
            camera.matrix_world = matrix
            camera.keyframe_insert("location", frame=frame)
            camera.keyframe_insert("rotation_euler", frame=frame)
        camera.matrix_world = start
        made.append(camera.animation_data.action)
        self.scene.frame_set(1)
        self.scene.render.motion_blur_position = "START"
        self.scene.render.motion_blur_shutter = spec.shutter

    def _set_world(self, photo: PhotoLight, made: list) -> None:
        light = photo.light
        world = bpy.data.worlds.new(f"world-{light.id}")
        made.append(world)
        nodes, links = world.node_tree.nodes, world.node_tree.links
        nodes.clear()
        output = nodes.new("ShaderNodeOutputWorld")
        background = nodes.new("ShaderNodeBackground")
        background.inputs["Strength"].default_value = light.params.get("strength", 1.0) * photo.strength
        colour = _WORLDS[light.kind](self, nodes, links, light, photo, background)
        links.new(colour, background.inputs["Color"])
        links.new(background.outputs["Background"], output.inputs["Surface"])
        world.cycles.sampling_method = "MANUAL"
        world.cycles.sample_map_resolution = self.settings.world_map_resolution
        self.scene.world = world

    def _world_hdri_file(self, nodes, links, light: Light, photo: PhotoLight, background):
        """An equirectangular HDRI turned by the photo's rotation."""
        image = self._images.get(light.id)
        if image is None:
            image = bpy.data.images.load(light.file, check_existing=True)
            self._images[light.id] = image
        texture = nodes.new("ShaderNodeTexEnvironment")
        texture.image = image
        coords = nodes.new("ShaderNodeTexCoord")
        mapping = nodes.new("ShaderNodeMapping")
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(photo.rotation_deg))
        links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
        return texture.outputs["Color"]

    def _world_sky(self, nodes, links, light: Light, photo: PhotoLight, background):
        """Blender's Sky Texture, the sun turned by the photo's rotation."""
        params = light.params
        sky = nodes.new("ShaderNodeTexSky")
        sky.sky_type = params["sky_type"]
        sky.sun_elevation = math.radians(params["sun_elevation_deg"])
        sky.sun_rotation = math.radians(photo.rotation_deg)
        for name in ("air_density", "aerosol_density", "ozone_density"):
            if name in params:
                setattr(sky, name, params[name])
        return sky.outputs["Color"]

    def _world_overcast(self, nodes, links, light: Light, photo: PhotoLight, background):
        """CIE overcast sky: luminance ``(1 + 2 sin(elevation)) / 3`` times the zenith value, tinted."""
        params = light.params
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
        background.inputs["Strength"].default_value *= params["zenith_radiance"]
        return tint.outputs["Color"]

    def _world_softbox(self, nodes, links, light: Light, photo: PhotoLight, background):
        """A dim surround with one round source: brightness ``ambient + intensity * t``, where t
        rises smoothly from 0 at the source's angular radius to 1 at 0.7 of it."""
        params = light.params
        azimuth = math.radians(params["azimuth_deg"] + photo.rotation_deg)
        elevation = math.radians(params["elevation_deg"])
        direction = (
            math.cos(elevation) * math.sin(azimuth),
            -math.cos(elevation) * math.cos(azimuth),
            math.sin(elevation),
        )
        coords = nodes.new("ShaderNodeTexCoord")
        dot = nodes.new("ShaderNodeVectorMath")
        dot.operation = "DOT_PRODUCT"
        dot.inputs[1].default_value = direction
        edge = nodes.new("ShaderNodeMapRange")
        edge.interpolation_type = "SMOOTHSTEP"
        radius = math.radians(params["radius_deg"])
        edge.inputs["From Min"].default_value = math.cos(radius)
        edge.inputs["From Max"].default_value = math.cos(0.7 * radius)
        level = nodes.new("ShaderNodeMath")
        level.operation = "MULTIPLY_ADD"
        level.inputs[1].default_value = params["intensity"]
        level.inputs[2].default_value = params["ambient"]
        tint = nodes.new("ShaderNodeMixRGB")
        tint.blend_type = "MULTIPLY"
        tint.inputs["Fac"].default_value = 1.0
        tint.inputs["Color2"].default_value = (*params["tint"], 1.0)
        links.new(coords.outputs["Generated"], dot.inputs[0])
        links.new(dot.outputs["Value"], edge.inputs["Value"])
        links.new(edge.outputs["Result"], level.inputs[0])
        links.new(level.outputs["Value"], tint.inputs["Color1"])
        return tint.outputs["Color"]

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
    return _mesh_object(
        name,
        np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], np.float32),
        np.array([[0, 1, 2], [0, 2, 3]], np.int32),
        None,
        0,
        made,
    )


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


def _material(name: str, spec: Material, made: list, *, chest: np.ndarray | None = None):
    material = bpy.data.materials.new(name)
    made.append(material)
    tree = material.node_tree
    bsdf = tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*spec.colour, 1.0)
    bsdf.inputs["Roughness"].default_value = spec.roughness
    if spec.subsurface > 0:
        bsdf.inputs["Subsurface Weight"].default_value = spec.subsurface
        bsdf.inputs["Subsurface Radius"].default_value = spec.subsurface_radius
        bsdf.inputs["Subsurface Scale"].default_value = spec.subsurface_scale_m
    if spec.pattern != "solid":
        _pattern(tree, bsdf, spec)
    if spec.print is not None and chest is not None:
        _print(tree, bsdf, spec.print, chest, name, made)
    if spec.skin is not None:
        _skin(tree, bsdf, spec)
    return material


def _skin(tree, bsdf, spec: Material) -> None:
    """Pores (a bump on the shading normal), red blotches, freckles and oily patches on
    object coordinates: shading only, the mesh and the height target stay the plain skin's."""
    look = spec.skin
    nodes, links = tree.nodes, tree.links
    coords = nodes.new("ShaderNodeTexCoord")
    where = (look.seed % 100003) / 97.0  # the person's place in the 4D noise

    def noise(per_m: float, detail: float, shift: float):
        texture = nodes.new("ShaderNodeTexNoise")
        texture.noise_dimensions = "4D"
        texture.inputs["Scale"].default_value = per_m
        texture.inputs["Detail"].default_value = detail
        texture.inputs["W"].default_value = where + shift
        links.new(coords.outputs["Object"], texture.inputs["Vector"])
        return texture.outputs["Fac"]

    def mix(factor, first, second):
        node = nodes.new("ShaderNodeMixRGB")
        if isinstance(factor, float):
            node.inputs["Fac"].default_value = factor
        else:
            links.new(factor, node.inputs["Fac"])
        for socket, value in (("Color1", first), ("Color2", second)):
            if isinstance(value, tuple):
                node.inputs[socket].default_value = (*value, 1.0)
            else:
                links.new(value, node.inputs[socket])
        return node.outputs["Color"]

    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = look.pore_depth
    bump.inputs["Distance"].default_value = look.pore_scale_m
    links.new(noise(1.0 / look.pore_scale_m, 2.0, 0.0), bump.inputs["Height"])
    links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    colour = spec.colour
    red = (min(1.0, colour[0] * 1.15), colour[1] * 0.65, colour[2] * 0.65)
    # Blotches a few centimetres across, present on about half the skin.
    blotches = nodes.new("ShaderNodeMapRange")
    blotches.inputs["From Min"].default_value, blotches.inputs["From Max"].default_value = 0.45, 0.75
    blotches.inputs["To Max"].default_value = look.redness
    links.new(noise(12.0, 3.0, 1.0), blotches.inputs["Value"])
    base = mix(blotches.outputs["Result"], colour, red)
    if look.freckles > 0:
        # Dots of 2-4 mm, where a coarser noise lets them (they cluster).
        dots = nodes.new("ShaderNodeTexVoronoi")
        dots.inputs["Scale"].default_value = 220.0
        links.new(coords.outputs["Object"], dots.inputs["Vector"])
        spot = _threshold(nodes, links, dots.outputs["Distance"], 0.28, invert=True)
        allowed = _threshold(nodes, links, noise(6.0, 2.0, 2.0), 1.0 - look.freckles)
        both = nodes.new("ShaderNodeMath")
        both.operation = "MULTIPLY"
        links.new(spot, both.inputs[0])
        links.new(allowed, both.inputs[1])
        brown = (colour[0] * 0.55, colour[1] * 0.4, colour[2] * 0.3)
        base = mix(both.outputs["Value"], base, brown)
    links.new(base, bsdf.inputs["Base Color"])
    rough = nodes.new("ShaderNodeMapRange")
    rough.inputs["To Min"].default_value = max(0.05, spec.roughness - look.roughness_variation)
    rough.inputs["To Max"].default_value = min(1.0, spec.roughness + look.roughness_variation)
    links.new(noise(25.0, 2.0, 3.0), rough.inputs["Value"])
    links.new(rough.outputs["Result"], bsdf.inputs["Roughness"])


# A print covers the chest's front: surfaces within this distance of the chest frame's plane
# that face out of the chest (a sleeve held in front is further out and keeps its fabric).
PRINT_SLAB_M = 0.06
PRINT_FACING = 0.25


def _print(tree, bsdf, spec: Print, chest: np.ndarray, name: str, made: list) -> None:
    """Project the print's picture along the chest frame's out axis onto the garment, over
    its fabric colour: colour only (the geometry and the height target are untouched)."""
    from datagen.prints import print_image

    pixels = print_image(spec)
    rows, cols = pixels.shape[:2]
    image = bpy.data.images.new(f"{name}-print", cols, rows, alpha=True)
    made.append(image)
    image.pixels.foreach_set((pixels[::-1].astype(np.float32) / 255.0).ravel())  # Blender's rows run upwards
    nodes, links = tree.nodes, tree.links
    coords = nodes.new("ShaderNodeTexCoord")
    geometry = nodes.new("ShaderNodeNewGeometry")
    origin, left, up, out = chest[:3, 3], chest[:3, 0], chest[:3, 1], chest[:3, 2]
    offset = nodes.new("ShaderNodeVectorMath")
    offset.operation = "SUBTRACT"
    links.new(coords.outputs["Object"], offset.inputs[0])
    offset.inputs[1].default_value = tuple(origin)
    height_m = spec.width_m * rows / cols

    def along(axis, scale: float, shift: float):
        dot = nodes.new("ShaderNodeVectorMath")
        dot.operation = "DOT_PRODUCT"
        links.new(offset.outputs["Vector"], dot.inputs[0])
        dot.inputs[1].default_value = tuple(axis / scale)
        add = nodes.new("ShaderNodeMath")
        add.operation = "ADD"
        links.new(dot.outputs["Value"], add.inputs[0])
        add.inputs[1].default_value = shift
        return add.outputs["Value"]

    uv = nodes.new("ShaderNodeCombineXYZ")
    links.new(along(left, spec.width_m, 0.5), uv.inputs["X"])
    links.new(along(up, height_m, 0.5), uv.inputs["Y"])
    texture = nodes.new("ShaderNodeTexImage")
    texture.image, texture.extension, texture.interpolation = image, "CLIP", "Cubic"
    links.new(uv.outputs["Vector"], texture.inputs["Vector"])
    # Where the print lands: its alpha, on surfaces facing out of the chest, near its plane.
    facing = nodes.new("ShaderNodeVectorMath")
    facing.operation = "DOT_PRODUCT"
    links.new(geometry.outputs["Normal"], facing.inputs[0])
    facing.inputs[1].default_value = tuple(out)
    in_front = _threshold(nodes, links, facing.outputs["Value"], PRINT_FACING)
    depth = nodes.new("ShaderNodeMath")
    depth.operation = "ABSOLUTE"
    links.new(along(out, 1.0, 0.0), depth.inputs[0])
    near = _threshold(nodes, links, depth.outputs["Value"], PRINT_SLAB_M, invert=True)
    cover = nodes.new("ShaderNodeMath")
    cover.operation = "MULTIPLY"
    links.new(texture.outputs["Alpha"], cover.inputs[0])
    links.new(in_front, cover.inputs[1])
    cover_near = nodes.new("ShaderNodeMath")
    cover_near.operation = "MULTIPLY"
    links.new(cover.outputs["Value"], cover_near.inputs[0])
    links.new(near, cover_near.inputs[1])
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    links.new(cover_near.outputs["Value"], mix.inputs["Factor"])
    base = bsdf.inputs["Base Color"]
    if base.is_linked:
        links.new(base.links[0].from_socket, mix.inputs["A"])
    else:
        mix.inputs["A"].default_value = base.default_value
    links.new(texture.outputs["Color"], mix.inputs["B"])
    links.new(mix.outputs["Result"], base)


def _pattern(tree, bsdf, spec: Material) -> None:
    """A procedural fabric on object (= world) coordinates: the pattern mixes the two colours."""
    nodes, links = tree.nodes, tree.links
    coords = nodes.new("ShaderNodeTexCoord")
    mapping = nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (
        0.0,
        math.radians(spec.pattern_angle_deg * 0.2),
        math.radians(spec.pattern_angle_deg),
    )
    mapping.inputs["Scale"].default_value = (1.0 / spec.pattern_scale_m,) * 3
    links.new(coords.outputs["Object"], mapping.inputs["Vector"])
    vector = mapping.outputs["Vector"]
    mix = nodes.new("ShaderNodeMixRGB")
    mix.inputs["Color1"].default_value = (*spec.colour, 1.0)
    mix.inputs["Color2"].default_value = (*spec.pattern_colour, 1.0)
    if spec.pattern in ("tiles", "brick"):
        bricks = nodes.new("ShaderNodeTexBrick")
        bricks.offset = 0.5 if spec.pattern == "brick" else 0.0
        bricks.inputs["Scale"].default_value = 1.0
        bricks.inputs["Mortar Size"].default_value = 0.02
        bricks.inputs["Brick Width"].default_value = 1.0
        bricks.inputs["Row Height"].default_value = 0.4 if spec.pattern == "brick" else 1.0
        bricks.inputs["Color1"].default_value = (*spec.colour, 1.0)
        bricks.inputs["Color2"].default_value = (*spec.pattern_colour, 1.0)
        bricks.inputs["Mortar"].default_value = (*(0.6 * c + 0.2 for c in spec.colour), 1.0)
        links.new(vector, bricks.inputs["Vector"])
        links.new(bricks.outputs["Color"], bsdf.inputs["Base Color"])
        return
    if spec.pattern in ("asphalt", "grass", "wood"):
        noise = nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = {"asphalt": 30.0, "grass": 12.0, "wood": 2.0}[spec.pattern]
        noise.inputs["Detail"].default_value = 6.0
        links.new(vector, noise.inputs["Vector"])
        factor = noise.outputs["Fac"]
        if spec.pattern == "wood":
            wave = nodes.new("ShaderNodeTexWave")
            wave.inputs["Scale"].default_value = 4.0
            wave.inputs["Distortion"].default_value = 6.0
            links.new(vector, wave.inputs["Vector"])
            factor = wave.outputs["Fac"]
        links.new(factor, mix.inputs["Fac"])
        links.new(mix.outputs["Color"], bsdf.inputs["Base Color"])
        return
    if spec.pattern == "stripes":
        wave = nodes.new("ShaderNodeTexWave")
        wave.inputs["Scale"].default_value = 1.0
        wave.inputs["Distortion"].default_value = 0.0
        links.new(vector, wave.inputs["Vector"])
        factor = _threshold(nodes, links, wave.outputs["Fac"], 0.6)
    elif spec.pattern == "checks":
        checker = nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = 1.0
        links.new(vector, checker.inputs["Vector"])
        factor = checker.outputs["Fac"]
    elif spec.pattern == "print":
        cells = nodes.new("ShaderNodeTexVoronoi")
        cells.inputs["Scale"].default_value = 1.5
        links.new(vector, cells.inputs["Vector"])
        factor = _threshold(nodes, links, cells.outputs["Distance"], 0.3, invert=True)
    else:  # denim and knit: fine noise and weave, with a bump for the weave's relief
        noise = nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 8.0 if spec.pattern == "denim" else 3.0
        noise.inputs["Detail"].default_value = 4.0
        links.new(vector, noise.inputs["Vector"])
        wave = nodes.new("ShaderNodeTexWave")
        wave.inputs["Scale"].default_value = 6.0 if spec.pattern == "denim" else 2.0
        links.new(vector, wave.inputs["Vector"])
        blend = nodes.new("ShaderNodeMath")
        blend.operation = "MULTIPLY"
        links.new(noise.outputs["Fac"], blend.inputs[0])
        links.new(wave.outputs["Fac"], blend.inputs[1])
        factor = blend.outputs["Value"]
        bump = nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = 0.15
        links.new(wave.outputs["Fac"], bump.inputs["Height"])
        links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    links.new(factor, mix.inputs["Fac"])
    links.new(mix.outputs["Color"], bsdf.inputs["Base Color"])


def _threshold(nodes, links, value, level: float, *, invert: bool = False):
    step = nodes.new("ShaderNodeMath")
    step.operation = "LESS_THAN" if invert else "GREATER_THAN"
    step.inputs[1].default_value = level
    links.new(value, step.inputs[0])
    return step.outputs["Value"]


def _corner_wall(backdrop) -> tuple[np.ndarray, np.ndarray]:
    """A wall at a right angle to the backdrop, from the group's line back past the backdrop."""
    angle = math.radians(backdrop.azimuth_deg)
    back = np.array([-math.sin(angle), math.cos(angle), 0.0])  # towards the backdrop
    side = np.array([math.cos(angle), math.sin(angle), 0.0]) * backdrop.corner_side
    base = side * backdrop.corner_distance_m
    near, far, height = base, base + back * (backdrop.distance_m + 2.0), np.array([0.0, 0.0, backdrop.size_m / 3])
    vertices = np.array([near, far, far + height, near + height], np.float32)
    return vertices, np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]], np.int32)


def _prop_mesh(prop) -> tuple[np.ndarray, np.ndarray]:
    """A prop's mesh standing on the ground, turned and placed (see :class:`datagen.scene.Prop`)."""
    if prop.shape in ("table", "railing", "counter"):
        return _assembly(prop)
    if prop.shape == "box":
        x, y = prop.width_m / 2, prop.depth_m / 2
        corners = np.array([[-x, -y], [x, -y], [x, y], [-x, y]])
    else:
        phi = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        corners = np.stack([np.cos(phi), np.sin(phi)], -1) * prop.width_m / 2
    n = len(corners)
    yaw = math.radians(prop.yaw_deg)
    turn = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    ring = corners @ turn.T + np.array(prop.position_m)
    vertices = np.concatenate([np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, prop.height_m)]]).astype(np.float32)
    faces = []
    for k in range(n):
        a, b = k, (k + 1) % n
        faces += [(a, b, n + b), (a, n + b, n + a)]
    faces += [(n, n + k, n + k + 1) for k in range(1, n - 1)]  # the top
    return vertices, np.array(faces, np.int32)


def _assembly(prop) -> tuple[np.ndarray, np.ndarray]:
    """A table (top and four legs), a railing (posts and two rails) or a counter (one block),
    as boxes ``(x, y, bottom, width, depth, height)`` in the prop's frame, turned and placed."""
    w, d, h = prop.width_m, prop.depth_m, prop.height_m
    if prop.shape == "table":
        leg = 0.05
        boxes = [(0.0, 0.0, h - 0.04, w, d, 0.04)]
        boxes += [(sx * (w / 2 - 0.08), sy * (d / 2 - 0.08), 0.0, leg, leg, h - 0.04)
                  for sx in (-1, 1) for sy in (-1, 1)]
    elif prop.shape == "railing":
        posts = max(2, int(w / 1.2) + 1)
        boxes = [(x, 0.0, 0.0, 0.05, 0.05, h) for x in np.linspace(-w / 2, w / 2, posts)]
        boxes += [(0.0, 0.0, h - 0.05, w, 0.06, 0.05), (0.0, 0.0, h * 0.45, w, 0.04, 0.04)]
    else:
        boxes = [(0.0, 0.0, 0.0, w, d, h)]
    yaw = math.radians(prop.yaw_deg)
    turn = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    vertices, faces = [], []
    for x, y, bottom, bw, bd, bh in boxes:
        corners = np.array([[sx, sy, sz] for sz in (0, 1) for sy in (-0.5, 0.5) for sx in (-0.5, 0.5)])
        points = corners * [bw, bd, bh] + [x, y, bottom]
        start = sum(len(v) for v in vertices)
        vertices.append(points @ turn.T + [prop.position_m[0], prop.position_m[1], 0.0])
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        faces += [(start + q[0], start + q[i], start + q[i + 1]) for q in quads for i in (1, 2)]
    return np.concatenate(vertices).astype(np.float32), np.array(faces, np.int32)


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


# One small function per light kind of the manifest; each returns the colour socket.
_WORLDS = {"hdri_file": Renderer._world_hdri_file, "sky": Renderer._world_sky, "overcast": Renderer._world_overcast,
           "softbox": Renderer._world_softbox}
