"""Scene recipes: the reviewable TOML files in ``blender_scenes/`` as frozen dataclasses.

A recipe states everything scene sampling draws from or decides (people, materials, ground,
backdrop, cameras, lights), one TOML table per section below; the build's other settings
(resolution, samples, seed) come from the command line. Its :func:`recipe_sha256` is
recorded with every build, so a folder is never resumed with another recipe. Pure Python.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
import typing
from dataclasses import asdict, dataclass
from pathlib import Path

RECIPE_DIR = Path(__file__).resolve().parents[1] / "blender_scenes"

Range = tuple[float, float]
Weights = dict[str, float]
RGB = tuple[float, float, float]


@dataclass(frozen=True)
class PersonsRecipe:
    count_weights: Weights
    age_groups: dict[str, dict]  # name -> {"weight", "anny_age": [low, high]}
    pose_weights: Weights
    phenotype: dict[str, list]  # gender_beta, muscle_beta, young_muscle, weight_beta, height_beta, proportions
    footprint_m: Weights  # adult, young
    yaw_deg: Range
    gap_m: Range
    depth_spread_m: Range

    @property
    def age_group_weights(self) -> Weights:
        return {name: float(group["weight"]) for name, group in self.age_groups.items()}

    def age_range(self, group: str) -> Range:
        low, high = self.age_groups[group]["anny_age"]
        return float(low), float(high)


TOP_KEYS = {"weight", "sleeves", "ease_m", "drape_m", "collar_m", "long"}
BOTTOM_KEYS = {"weight", "legs", "ease_m", "flare_m", "drape_m"}
HAIR_KEYS = {"weight", "length", "volume_m", "curl_m", "extra"}


@dataclass(frozen=True)
class GarmentsRecipe:
    base_offset_m: float
    bend_m: Range
    fold_wavelength_m: Range
    wrinkle_m: Range
    hem_ridge_m: Range
    drape_count: Range
    tops: dict[str, dict]
    bottoms: dict[str, dict]
    skirt_length: Range


@dataclass(frozen=True)
class HairRecipe:
    styles: dict[str, dict]
    beard_probability: float
    beard_m: Range
    headwear_weights: Weights
    held_weights: Weights


@dataclass(frozen=True)
class MaterialsRecipe:
    cloth_roughness: Range
    garment_value: Range
    neutral_share: float
    saturated_share: float
    saturation_vivid: Range
    saturation_muted: Range
    skin_jitter: Range
    hair_jitter: Range
    patterns: Weights
    pattern_scale_m: Range
    lip_tint: RGB
    skin_roughness: float
    skin_subsurface: float
    skin_subsurface_radius: RGB
    skin_subsurface_scale_m: float
    eye_colour: RGB
    eye_roughness: float
    shoe_darkening: float
    shoe_roughness: float
    hair_roughness: float


@dataclass(frozen=True)
class GroundRecipe:
    size_m: float
    albedo: Range
    roughness: Range
    patterns: Weights
    pattern_scale_m: Range


@dataclass(frozen=True)
class BackdropRecipe:
    probability: float
    size_m: float
    distance_m: Range
    azimuth_deg: Range
    albedo: Range
    roughness: float
    patterns: Weights
    pattern_scale_m: Range
    corner_probability: float


@dataclass(frozen=True)
class PropsRecipe:
    count: Range
    clearance_m: float
    distance_m: Range
    angle_deg: Range
    shape_weights: Weights
    width_m: Range
    height_m: Range
    albedo: Range
    roughness: Range


@dataclass(frozen=True)
class PrintsRecipe:
    """Prints on tops (recipe v3): graphics that are colour, not geometry."""

    probability: float
    kind_weights: Weights
    width_m: Range
    height_below_shoulders_m: Range
    ink_value: Range


@dataclass(frozen=True)
class OccludersRecipe:
    """Things in front of the persons (recipe v3): tables, railings, counters."""

    probability: float
    kind_weights: Weights
    gap_m: Range
    height_m: dict[str, list]
    albedo: Range
    roughness: Range


@dataclass(frozen=True)
class SkinRecipe:
    """Skin and make-up that photos show (recipe v3): shading only, never geometry."""

    pore_scale_m: Range
    pore_depth: Range
    redness: Range
    freckle_probability: float
    freckles: Range
    roughness_variation: Range
    makeup_probability: float
    lipstick_value: Range
    # Shoes in a colour of their own (else the trousers' colour, darker).
    shoe_colour_probability: float


@dataclass(frozen=True)
class FacesRecipe:
    """Expressions (recipe v3): anny's facial actions, drawn per person.

    ``expressions``: name -> ``{weight, actions}``, where ``actions`` maps a facial action
    (or several joined by ``+``, which get the same draw) to its [low, high] range.
    """

    expressions: dict[str, dict]


@dataclass(frozen=True)
class BystandersRecipe:
    """People in the background (recipe v3), outside every mask."""

    probability: float
    count: Range
    behind_m: Range
    across_m: Range


@dataclass(frozen=True)
class BlurRecipe:
    """Cameras like phones (recipe v3): depth of field and a little camera shake."""

    dof_probability: float
    fstop: Range
    shake_probability: float
    shake_deg: Range
    shutter: Range


@dataclass(frozen=True)
class CameraRecipe:
    views: int
    sensor_mm: float
    front_probability: float
    front_azimuth_deg: Range
    azimuth_deg: Range
    azimuth_limit_with_backdrop_deg: float
    min_height_m: float
    look_at_jitter: float
    roll_sd_deg: float
    clip_m: Range
    lenses: dict[str, dict]  # name -> {"weight", "focal_mm": [low, high]}

    @property
    def lens_weights(self) -> Weights:
        return {name: float(lens["weight"]) for name, lens in self.lenses.items()}


@dataclass(frozen=True)
class Framing:
    """One framing of the ``[framings]`` table; see the recipe's comments."""

    weight: float
    cut: float
    margin: Range
    elevation_deg: Range
    persons: str


@dataclass(frozen=True)
class LightsRecipe:
    per_view: int
    strength: Range
    exposure_key: Range


@dataclass(frozen=True)
class Recipe:
    """One kind of scene; see ``blender_scenes/default.toml`` for the meaning of each key."""

    name: str
    persons: PersonsRecipe
    garments: GarmentsRecipe
    hair: HairRecipe
    materials: MaterialsRecipe
    ground: GroundRecipe
    backdrop: BackdropRecipe
    props: PropsRecipe
    camera: CameraRecipe
    framings: dict[str, Framing]
    lights: LightsRecipe
    # Optional sections (recipe v3); absent ones are left out of the record, so that a
    # recipe without them keeps its digest.
    prints: PrintsRecipe | None = None
    blur: BlurRecipe | None = None
    occluders: OccludersRecipe | None = None
    skin: SkinRecipe | None = None
    bystanders: BystandersRecipe | None = None
    faces: FacesRecipe | None = None

    def as_dict(self) -> dict:
        """Plain JSON types (tuples become lists), as recorded in build.json and shards."""
        record = json.loads(json.dumps(asdict(self)))
        return {key: value for key, value in record.items() if not (key in _OPTIONAL and value is None)}


def recipe_sha256(recipe: Recipe) -> str:
    """A digest of the recipe's content (key order and file formatting do not enter)."""
    return hashlib.sha256(json.dumps(recipe.as_dict(), sort_keys=True).encode()).hexdigest()


def recipe_differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """``section.key: old -> new`` for every value that differs between two ``as_dict`` records."""
    lines = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            lines += recipe_differences(a, b, f"{prefix}{key}.")
        elif a != b:
            lines.append(f"{prefix}{key}: {json.dumps(a)} -> {json.dumps(b)}")
    return lines


_OPTIONAL = {f.name for f in dataclasses.fields(Recipe) if f.default is None}
_SECTIONS = {f.name: f.type for f in dataclasses.fields(Recipe) if f.name not in ("name", "framings", *_OPTIONAL)}


def load_recipe(name_or_path: str | Path) -> Recipe:
    """Load ``blender_scenes/<name>.toml`` or a TOML file at a path.

    Raises:
        ValueError: a missing file, a missing or unknown key, or a bad value, named in one line.
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = RECIPE_DIR / f"{name_or_path}.toml"
    if not path.exists():
        known = ", ".join(sorted(p.stem for p in RECIPE_DIR.glob("*.toml")))
        raise ValueError(f"{path}: no such recipe; known recipes: {known}")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None
    hints = typing.get_type_hints(Recipe)
    unknown = sorted(set(raw) - set(hints))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {', '.join(unknown)}; compare with blender_scenes/default.toml")
    if "name" not in raw:
        raise ValueError(f"{path}: missing key 'name'; compare with blender_scenes/default.toml")
    sections = {}
    for section in _SECTIONS:
        if section not in raw:
            raise ValueError(f"{path}: missing key [{section}]; compare with blender_scenes/default.toml")
        sections[section] = _section(hints[section], raw[section], f"{path}: [{section}]")
    if "framings" not in raw or not raw["framings"]:
        raise ValueError(f"{path}: missing key [framings]; compare with blender_scenes/default.toml")
    sections["framings"] = {name: _section(Framing, table, f"{path}: [framings] {name}")
                            for name, table in raw["framings"].items()}
    for section in _OPTIONAL:
        if section in raw:
            sections[section] = _section(_optional_type(hints[section]), raw[section], f"{path}: [{section}]")
    recipe = Recipe(name=str(raw["name"]), **sections)
    _check(recipe, path)
    return recipe


def _optional_type(hint):
    """``X | None`` -> ``X``."""
    return next(arg for arg in typing.get_args(hint) if arg is not type(None))


def _section(cls, table: dict, where: str):
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(table) - set(hints))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; compare with blender_scenes/default.toml")
    values = {}
    for key, kind in hints.items():
        if key not in table:
            raise ValueError(f"{where}: missing key {key!r}; compare with blender_scenes/default.toml")
        try:
            values[key] = _convert(kind, table[key])
        except (TypeError, ValueError) as error:
            raise ValueError(f"{where}: {key} = {table[key]!r}: {error}") from None
    return cls(**values)


def _convert(kind, value):
    if kind is float:
        return float(value)
    if kind is int:
        if isinstance(value, bool) or int(value) != value:
            raise ValueError("must be a whole number")
        return int(value)
    if kind in (Range, RGB):
        items = tuple(float(v) for v in value)
        size = 2 if kind == Range else 3
        if len(items) != size:
            raise ValueError(f"must be a list of {size} numbers")
        if kind == Range and items[0] > items[1]:
            raise ValueError("the low end is above the high end")
        return items
    if kind == Weights:
        return {str(k): float(v) for k, v in dict(value).items()}
    if kind is str:
        return str(value)
    return dict(value)


def _weights(table: dict[str, dict]) -> Weights:
    return {name: float(entry["weight"]) for name, entry in table.items()}


def _check(recipe: Recipe, path: Path) -> None:
    persons = recipe.persons
    garments, hair = recipe.garments, recipe.hair
    for label, table, keys in (
        ("garments.tops", garments.tops, TOP_KEYS),
        ("garments.bottoms", garments.bottoms, BOTTOM_KEYS),
        ("hair.styles", hair.styles, HAIR_KEYS),
    ):
        for name, entry in table.items():
            if set(entry) != keys:
                raise ValueError(f"{path}: {label}.{name} needs exactly the keys {', '.join(sorted(keys))}")
            for key, value in entry.items():
                if isinstance(value, list):
                    _convert(Range, value)
    if not {t["sleeves"] for t in garments.tops.values()} <= {"none", "short", "elbow", "long"}:
        raise ValueError(f"{path}: garments.tops sleeves must be none, short, elbow or long")
    if not {b["legs"] for b in garments.bottoms.values()} <= {"long", "capri", "shorts", "skirt"}:
        raise ValueError(f"{path}: garments.bottoms legs must be long, capri, shorts or skirt")
    if not {h["extra"] for h in hair.styles.values()} <= {"none", "ponytail", "bun"}:
        raise ValueError(f"{path}: hair.styles extra must be none, ponytail or bun")
    if not set(hair.held_weights) <= {"none", "bag", "phone", "cup"}:
        raise ValueError(f"{path}: hair.held_weights keys must be none, bag, phone, cup")
    if not set(hair.headwear_weights) <= {"none", "cap", "beanie", "hat"}:
        raise ValueError(f"{path}: hair.headwear_weights keys must be none, cap, beanie, hat")
    if not set(recipe.materials.patterns) <= {"solid", "stripes", "checks", "print", "denim", "knit"}:
        raise ValueError(f"{path}: materials.patterns keys must be solid, stripes, checks, print, denim, knit")
    weight_tables = (("count_weights", persons.count_weights), ("pose_weights", persons.pose_weights),
                     ("age_groups", persons.age_group_weights), ("garments.tops", _weights(garments.tops)),
                     ("garments.bottoms", _weights(garments.bottoms)), ("hair.styles", _weights(hair.styles)),
                     ("hair.headwear_weights", hair.headwear_weights), ("hair.held_weights", hair.held_weights),
                     ("materials.patterns", recipe.materials.patterns))
    for label, weights in weight_tables:
        if not weights or min(weights.values()) < 0 or sum(weights.values()) <= 0:
            raise ValueError(f"{path}: {label} must be non-negative weights with a positive sum")
    if not set(persons.count_weights) <= {"1", "2", "3"}:
        raise ValueError(f"{path}: count_weights keys must be 1, 2 or 3 persons")
    for group in persons.age_groups:
        persons.age_range(group)
    phenotype_keys = {"gender_beta", "muscle_beta", "young_muscle", "weight_beta", "height_beta", "proportions"}
    if set(persons.phenotype) != phenotype_keys or set(persons.footprint_m) != {"adult", "young"}:
        raise ValueError(f"{path}: persons.phenotype needs {', '.join(sorted(phenotype_keys))}; "
                         "persons.footprint_m needs adult and young")
    for label, weights in (("framings", {k: f.weight for k, f in recipe.framings.items()}),
                           ("lenses", recipe.camera.lens_weights)):
        if not weights or min(weights.values()) < 0 or sum(weights.values()) <= 0:
            raise ValueError(f"{path}: {label} must have non-negative weights with a positive sum")
    for name, framing in recipe.framings.items():
        if framing.persons not in ("all", "one") or not 0.0 <= framing.cut < 1.0:
            raise ValueError(f"{path}: [framings] {name}: persons must be \"all\" or \"one\" and cut in [0, 1)")
    for name, lens in recipe.camera.lenses.items():
        _convert(Range, lens["focal_mm"])
    if recipe.camera.views < 1 or recipe.lights.per_view < 1:
        raise ValueError(f"{path}: camera.views and lights.per_view must be at least 1")
