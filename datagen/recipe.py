"""Scene recipes: the reviewable TOML files in ``blender_scenes/`` as a frozen dataclass.

A recipe states the ranges that scene sampling draws from (people, ground, backdrop,
cameras, lights); the build's other settings (resolution, samples, seed) come from the
command line. Pure Python: no bpy, no torch.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass
from pathlib import Path

RECIPE_DIR = Path(__file__).resolve().parents[1] / "blender_scenes"

Range = tuple[float, float]


@dataclass(frozen=True)
class Recipe:
    """Sampling ranges for one kind of scene; see ``blender_scenes/default.toml``."""

    name: str
    person_count_weights: dict[str, float]
    age_group_weights: dict[str, float]
    age_group_values: dict[str, Range]
    pose_weights: dict[str, float]
    gap_m: Range
    depth_spread_m: Range
    skirt_probability: float
    hair_probability: float
    sleeve_weights: dict[str, float]
    leg_weights: dict[str, float]
    ground_albedo: Range
    ground_roughness: Range
    backdrop_probability: float
    backdrop_distance_m: Range
    backdrop_albedo: Range
    azimuth_deg: Range
    elevation_deg: Range
    focal_mm: Range
    sensor_mm: float
    framing_margin: Range
    look_at_jitter: float
    views: int
    photos_per_view: int
    light_strength: Range
    exposure_key: Range

    def as_dict(self) -> dict:
        return asdict(self)


def load_recipe(name_or_path: str | Path) -> Recipe:
    """Load ``blender_scenes/<name>.toml`` or a TOML file at a path.

    Raises:
        ValueError: a missing file, a missing or unknown key, or a bad range, named in one line.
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
    try:
        persons, ground, backdrop, camera, lights = (raw[k] for k in ("persons", "ground", "backdrop", "camera", "lights"))
        recipe = Recipe(
            name=raw["name"],
            person_count_weights={str(k): float(v) for k, v in persons["count_weights"].items()},
            age_group_weights={k: float(v["weight"]) for k, v in persons["age_groups"].items()},
            age_group_values={k: _range(v["anny_age"]) for k, v in persons["age_groups"].items()},
            pose_weights=dict(persons["pose_weights"]),
            gap_m=_range(persons["gap_m"]),
            depth_spread_m=_range(persons["depth_spread_m"]),
            skirt_probability=float(persons["skirt_probability"]),
            hair_probability=float(persons["hair_probability"]),
            sleeve_weights=dict(persons["sleeve_weights"]),
            leg_weights=dict(persons["leg_weights"]),
            ground_albedo=_range(ground["albedo"]),
            ground_roughness=_range(ground["roughness"]),
            backdrop_probability=float(backdrop["probability"]),
            backdrop_distance_m=_range(backdrop["distance_m"]),
            backdrop_albedo=_range(backdrop["albedo"]),
            azimuth_deg=_range(camera["azimuth_deg"]),
            elevation_deg=_range(camera["elevation_deg"]),
            focal_mm=_range(camera["focal_mm"]),
            sensor_mm=float(camera["sensor_mm"]),
            framing_margin=_range(camera["framing_margin"]),
            look_at_jitter=float(camera["look_at_jitter"]),
            views=int(camera["views"]),
            photos_per_view=int(lights["per_view"]),
            light_strength=_range(lights["strength"]),
            exposure_key=_range(lights["exposure_key"]),
        )
    except KeyError as error:
        raise ValueError(f"{path}: missing key {error}; compare with blender_scenes/default.toml") from None
    for label, weights in (("count_weights", recipe.person_count_weights), ("pose_weights", recipe.pose_weights)):
        if not weights or min(weights.values()) < 0 or sum(weights.values()) <= 0:
            raise ValueError(f"{path}: {label} must be non-negative weights with a positive sum")
    if not set(recipe.person_count_weights) <= {"1", "2", "3"}:
        raise ValueError(f"{path}: count_weights keys must be 1, 2 or 3 persons")
    return recipe


def _range(value) -> Range:
    low, high = (float(v) for v in value)
    if low > high:
        raise ValueError(f"range {value} has its low end above its high end")
    return (low, high)
