"""The scene description: every decision about one scene, as frozen dataclasses (pure Python).

:mod:`datagen.sampling` draws a :class:`Scene` from (seed, scene index, recipe, lights);
:func:`datagen.cameras.frame_views` then places each view's :class:`Camera` around the posed
persons (numpy, no bpy); :mod:`datagen.blender` only turns the finished description and the
persons' meshes into pixels. Nothing the renderer does is decided anywhere else, so the
description (recorded in every sample's metadata) says exactly what was rendered.

Units: metres, degrees, linear RGB albedo in [0, 1]; world axes Z up, the group's front
faces -Y (cameras at azimuth 0 stand on -Y looking at +Y).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Material:
    """A Principled BSDF: colour, roughness and optional subsurface scattering."""

    colour: RGB
    roughness: float
    subsurface: float = 0.0
    subsurface_radius: RGB = (1.0, 0.35, 0.2)
    subsurface_scale_m: float = 0.0


@dataclass(frozen=True)
class Person:
    """One person: body, pose candidates, placement, clothing cut and materials.

    Attributes:
        phenotype: anny's gender, age, muscle, weight, height, proportions, each in [0, 1].
        pose_candidates: bone -> (rx, ry, rz) degrees; the body module takes the first
            that does not intersect itself.
        yaw_deg, position_m: turn about Z and (x, y) of the body's centre on the ground.
        footprint_m: the nominal radius used for spacing.
        sleeves: ``long``, ``short`` or ``none``; legs: ``long`` or ``shorts``.
        skirt, hair: whether the skirt and hair shells are worn.
        materials: part name -> material, for every part the person has (``skin``,
            ``eyes``, ``top``, ``bottom``, ``shoes``, and ``skirt``, ``hair`` when worn).
    """

    age_group: str
    phenotype: dict[str, float]
    pose_family: str
    pose_candidates: tuple[dict[str, list[float]], ...]
    yaw_deg: float
    position_m: tuple[float, float]
    footprint_m: float
    sleeves: str
    legs: str
    skirt: bool
    hair: bool
    materials: dict[str, Material]


@dataclass(frozen=True)
class Ground:
    size_m: float
    material: Material


@dataclass(frozen=True)
class Backdrop:
    """A wall behind the group: ``distance_m`` from the origin, turned ``azimuth_deg`` about Z."""

    size_m: float
    distance_m: float
    azimuth_deg: float
    material: Material


@dataclass(frozen=True)
class Light:
    """A resolved ``hdri_manifest.json`` entry; ``file`` is the verified HDRI path (``hdri_file`` only)."""

    id: str
    kind: str
    params: dict
    split: str
    sha256: str | None = None
    file: str | None = field(default=None, compare=False)


@dataclass(frozen=True)
class PhotoLight:
    """The illumination of one photo: a light, turned about Z, scaled, and the exposure key."""

    light: Light
    rotation_deg: float
    strength: float
    exposure_key: float


@dataclass(frozen=True)
class Shot:
    """Where a view's camera goes, relative to the persons' bounding sphere (centre c, radius r).

    The camera looks at ``c + look_at_jitter * r`` from azimuth/elevation, at the distance at
    which the sphere spans ``1 / margin`` of the image, rolled by ``roll_deg``, never lower
    than ``min_height_m``.
    """

    azimuth_deg: float
    elevation_deg: float
    focal_mm: float
    sensor_mm: float
    margin: float
    look_at_jitter: tuple[float, float, float]
    roll_deg: float
    min_height_m: float
    clip_m: tuple[float, float]


@dataclass(frozen=True)
class Camera:
    """A square pinhole camera, placed.

    Attributes:
        resolution: image side, pixels.
        focal_mm, sensor_mm: lens and sensor width (horizontal fit).
        K: 3x3 OpenCV intrinsics, pixels (top-left pixel centre at (0, 0)).
        cam_to_world: 4x4, OpenCV camera axes (x right, y down, z forward), metres.
        clip_m: near and far clipping distances.
    """

    resolution: int
    focal_mm: float
    sensor_mm: float
    K: tuple[tuple[float, ...], ...]
    cam_to_world: tuple[tuple[float, ...], ...]
    clip_m: tuple[float, float]


@dataclass(frozen=True)
class View:
    """One viewpoint: its shot, its photos (one per illumination), and, once framed, its camera."""

    shot: Shot
    photos: tuple[PhotoLight, ...]
    camera: Camera | None = None


@dataclass(frozen=True)
class Scene:
    """Everything about one scene attempt; ``render_seed`` seeds Cycles."""

    seed: int
    scene: int
    attempt: int
    recipe: str
    render_seed: int
    persons: tuple[Person, ...]
    ground: Ground
    backdrop: Backdrop | None
    views: tuple[View, ...]

    def with_views(self, views: tuple[View, ...]) -> "Scene":
        return replace(self, views=tuple(views))

    def to_json(self) -> dict:
        """Plain JSON types; light file paths (machine-specific) are left out, their sha256 stays."""
        return _jsonable(asdict(self))


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items() if k != "file"}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value
