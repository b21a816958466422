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
class Print:
    """A graphic printed on a garment's front: colour only, no geometry (recipe v3).

    Attributes:
        kind: ``text`` (words), ``number`` (a sports number), ``logo`` (a letter mark in a
            shape), ``photo`` (a picture of blobs and gradients) or ``graphic`` (bold shapes
            and bands); drawn by :func:`datagen.prints.print_image` from ``seed``.
        text: the words or digits of ``text``, ``number`` and ``logo``.
        ink: the print's colours (1-3), linear RGB.
        width_m: the print's width on the chest; its height follows its picture.
        below_shoulders_m: how far below the shoulders its centre sits.
        seed: every other random choice of the picture (font, layout, shapes).
    """

    kind: str
    text: str
    ink: tuple[RGB, ...]
    width_m: float
    below_shoulders_m: float
    seed: int


@dataclass(frozen=True)
class SkinLook:
    """What photos show of skin and no geometry holds (recipe v3), drawn per person.

    Attributes:
        pore_scale_m: the pores' size (a fine noise on the shading normal, not on the mesh).
        pore_depth: the strength of that bump, 0-1.
        redness: how far blotches (cheeks, nose, knuckles) go towards a red tint, 0-1.
        freckles: how much of the skin freckled dots cover, 0 = none.
        roughness_variation: the roughness' swing about its mean (oily and matte patches).
        seed: where in the noise the person's skin lies.
    """

    pore_scale_m: float
    pore_depth: float
    redness: float
    freckles: float
    roughness_variation: float
    seed: int


@dataclass(frozen=True)
class Material:
    """A Principled BSDF: colour, roughness, optional subsurface scattering and fabric pattern.

    ``pattern`` is ``solid``, ``stripes``, ``checks``, ``print``, ``denim`` or ``knit``: a
    procedural texture mixing ``colour`` and ``pattern_colour`` with a repeat of
    ``pattern_scale_m`` metres, turned by ``pattern_angle_deg``. ``print``: a graphic on the
    front of a top (:class:`Print`), over the fabric. ``skin``: pores, redness and
    freckles (:class:`SkinLook`), for skin and lips.
    """

    colour: RGB
    roughness: float
    subsurface: float = 0.0
    subsurface_radius: RGB = (1.0, 0.35, 0.2)
    subsurface_scale_m: float = 0.0
    pattern: str = "solid"
    pattern_colour: RGB = (0.0, 0.0, 0.0)
    pattern_scale_m: float = 0.02
    pattern_angle_deg: float = 0.0
    print: Print | None = None
    skin: SkinLook | None = None


@dataclass(frozen=True)
class Garment:
    """One garment's cut and shape (see :mod:`datagen.garments` and the recipe's ``[garments]``).

    Attributes:
        layer: ``top`` or ``bottom``; kind: its name in the recipe.
        sleeves: ``none``, ``short``, ``elbow``, ``long`` (tops); legs: ``long``, ``capri``,
            ``shorts``, ``skirt`` or ``bare`` (bottoms).
        ease_m, flare_m: looseness, and the extra reached at a free end.
        drape_m, drape_count: vertical folds: depth at the free end, how many round.
        collar_m: collar band height (tops).
        long: a top's skirt extension, or a skirt's length, as a share from hips to ankles.
        bend_m, wavelength_m: compression rings at bent joints: depth at a right angle, spacing.
        wrinkle_m, hem_m: fine wrinkles, and the height of hems, cuffs and waistbands.
        seed: the fold pattern's phases.
        base_offset_m: the shell's distance from the skin before any ease or fold (the
            recipe's ``garments.base_offset_m``; shoes stand off the feet by the top's).
    """

    layer: str
    kind: str
    sleeves: str
    legs: str
    ease_m: float
    flare_m: float
    drape_m: float
    drape_count: float
    collar_m: float
    long: float
    bend_m: float
    wavelength_m: float
    wrinkle_m: float
    hem_m: float
    seed: int
    base_offset_m: float = 0.004


@dataclass(frozen=True)
class Hair:
    """A hair style cut from anny's hair proxy: ``length`` (share of its height kept from the top,
    1 = none), ``volume_m``, ``curl_m``, ``extra`` (``none``, ``ponytail``, ``bun``); and the
    beard (``beard_m``, 0 = none), ``headwear`` (``none``, ``cap``, ``beanie``, ``hat``) and what
    one hand holds (``held``: ``none``, ``bag``, ``phone``, ``cup``; ``held_side`` ``L`` or ``R``)."""

    style: str
    length: float
    volume_m: float
    curl_m: float
    extra: str
    beard_m: float
    headwear: str
    seed: int
    held: str = "none"
    held_side: str = "R"


@dataclass(frozen=True)
class Person:
    """One person: body, pose candidates, placement, clothing cut and materials.

    Attributes:
        phenotype: anny's gender, age, muscle, weight, height, proportions, each in [0, 1].
        pose_candidates: bone -> (rx, ry, rz) degrees; the body module takes the first
            that does not intersect itself.
        yaw_deg, position_m: turn about Z and (x, y) of the body's centre on the ground.
        footprint_m: the nominal radius used for spacing.
        top, bottom: the garments.
        hair: hair style, beard and headwear.
        materials: part name -> material, for every part a person may have: ``skin``,
            ``lips``, ``eyes``, ``brows``, ``top``, ``bottom``, ``shoes``, ``hair``, ``beard``,
            ``headwear``.
        expression: anny's facial actions (ARKit-style blend shapes such as ``jawOpen``,
            ``mouthSmileLeft``) and their weights in [0, 1]; empty: the neutral face (recipe v3).
    """

    age_group: str
    phenotype: dict[str, float]
    pose_family: str
    pose_candidates: tuple[dict[str, list[float]], ...]
    yaw_deg: float
    position_m: tuple[float, float]
    footprint_m: float
    top: Garment
    bottom: Garment
    hair: Hair
    materials: dict[str, Material]
    expression: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Ground:
    size_m: float
    material: Material


@dataclass(frozen=True)
class Backdrop:
    """A wall behind the group: ``distance_m`` from the origin, turned ``azimuth_deg`` about Z;
    with ``corner_side`` (-1 or 1, 0 = none) a second wall meets it at a right angle on that side."""

    size_m: float
    distance_m: float
    azimuth_deg: float
    material: Material
    corner_side: int = 0
    corner_distance_m: float = 0.0


@dataclass(frozen=True)
class Prop:
    """A thing standing on the ground: centre (x, y), size, turn, material.

    ``shape``: ``box`` or ``column`` (around and behind the group), or, in front of it
    (recipe v3, hiding part of the persons; never part of a person's mask): ``table`` (a
    top on four legs), ``railing`` (posts and two rails) or ``counter`` (a solid block).
    """

    shape: str
    position_m: tuple[float, float]
    width_m: float
    depth_m: float
    height_m: float
    yaw_deg: float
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
    """Where a view's camera goes, relative to the framed region's bounding sphere (centre c, radius r).

    The framed region is the part above ``cut`` (a share of each person's height) of the
    persons ``subjects`` (indices into the scene's persons). The camera looks at
    ``c + look_at_jitter * r`` from azimuth/elevation, at the distance at which the sphere
    spans ``1 / margin`` of the image, rolled by ``roll_deg``, never lower than
    ``min_height_m``. Recipe v3: ``fstop`` (None: all in focus) sets a depth of field
    focused on the framed persons; ``shake_deg`` (pitch, yaw) turns the camera during the
    exposure of ``shutter`` frames (motion blur).
    """

    framing: str
    subjects: tuple[int, ...]
    cut: float
    lens: str
    azimuth_deg: float
    elevation_deg: float
    focal_mm: float
    sensor_mm: float
    margin: float
    look_at_jitter: tuple[float, float, float]
    roll_deg: float
    min_height_m: float
    clip_m: tuple[float, float]
    fstop: float | None = None
    shake_deg: tuple[float, float] = (0.0, 0.0)
    shutter: float = 0.0


@dataclass(frozen=True)
class Camera:
    """A square pinhole camera, placed.

    Attributes:
        resolution: image side, pixels.
        focal_mm, sensor_mm: lens and sensor width (horizontal fit).
        K: 3x3 OpenCV intrinsics, pixels (top-left pixel centre at (0, 0)).
        cam_to_world: 4x4, OpenCV camera axes (x right, y down, z forward), metres.
        clip_m: near and far clipping distances.
        fstop, focus_m: depth of field (None: a pinhole, all in focus).
        shake_deg, shutter: camera shake during the exposure (pitch, yaw; frames).
    """

    resolution: int
    focal_mm: float
    sensor_mm: float
    K: tuple[tuple[float, ...], ...]
    cam_to_world: tuple[tuple[float, ...], ...]
    clip_m: tuple[float, float]
    fstop: float | None = None
    focus_m: float | None = None
    shake_deg: tuple[float, float] = (0.0, 0.0)
    shutter: float = 0.0

    @property
    def blurred(self) -> bool:
        """Whether the photos are rendered with a lens or motion blur (the data passes never are)."""
        return self.fstop is not None or (self.shutter > 0 and any(self.shake_deg))


@dataclass(frozen=True)
class View:
    """One viewpoint: its shot, its photos (one per illumination), and, once framed, its camera."""

    shot: Shot
    photos: tuple[PhotoLight, ...]
    camera: Camera | None = None


@dataclass(frozen=True)
class Bystander:
    """Somebody in the background (recipe v3): a copy of person ``source``'s meshes (0-based),
    turned by ``yaw_deg`` about its own centre and moved by ``offset_m`` (x, y), never in a
    mask (id 0), out of focus where the view has a depth of field."""

    source: int
    offset_m: tuple[float, float]
    yaw_deg: float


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
    props: tuple[Prop, ...] = ()
    bystanders: tuple[Bystander, ...] = ()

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
