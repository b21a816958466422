"""Scene sampling: (seed, scene index, recipe, lights) -> a JSON-serialisable scene description.

Sample first, render second: everything random about a scene is drawn here, from a numpy
generator seeded by ``(seed, scene index, attempt)`` only, so scene k is the same whatever
else is built, and the Blender side is a deterministic function of the description.
Pure Python: no bpy, no torch.
"""

from __future__ import annotations

import numpy as np

from datagen.poses import sample_pose
from datagen.recipe import Recipe

# Candidate poses per person: the body module takes the first that does not intersect itself.
POSE_CANDIDATES = 6
# Skin tones across the human range, linear RGB albedo, from very light to very dark
# (after the Fitzpatrick I-VI / Monk scale swatches, converted to linear reflectance).
SKIN_TONES = np.array([
    [0.83, 0.62, 0.52], [0.74, 0.52, 0.40], [0.62, 0.42, 0.30], [0.50, 0.32, 0.21],
    [0.38, 0.23, 0.14], [0.26, 0.15, 0.09], [0.17, 0.10, 0.06], [0.10, 0.06, 0.04],
])
# Hair albedo (black, dark brown, brown, light brown, blond, auburn, grey, white) and how
# common each is, roughly as in the world's population.
HAIR_COLOURS = np.array([
    [0.02, 0.015, 0.01], [0.06, 0.035, 0.02], [0.15, 0.08, 0.04], [0.35, 0.22, 0.10],
    [0.55, 0.40, 0.20], [0.30, 0.08, 0.03], [0.45, 0.45, 0.45], [0.75, 0.72, 0.65],
])
HAIR_WEIGHTS = np.array([0.35, 0.25, 0.14, 0.08, 0.06, 0.04, 0.05, 0.03])


def scene_rng(seed: int, scene: int, attempt: int = 0) -> np.random.Generator:
    """The generator of one scene attempt; independent of every other scene."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(scene), int(attempt)]))


def sample_scene(seed: int, scene: int, recipe: Recipe, lights: list[dict], *, views: int | None = None,
                 photos_per_view: int | None = None, attempt: int = 0) -> dict:
    """The description of one scene.

    Args:
        seed: the dataset seed.
        scene: the scene index.
        recipe: sampling ranges.
        lights: the manifest entries allowed for this scene (for example the train split).
        views, photos_per_view: override the recipe's counts.
        attempt: retry number; a failed scene is redrawn with ``attempt + 1``.
    Returns:
        A dict of plain JSON types: ``persons``, ``ground``, ``backdrop``, ``views`` (each
        with camera and ``photos``), ``seed``, ``scene``, ``attempt``, ``render_seed``.
    """
    rng = scene_rng(seed, scene, attempt)
    views = views or recipe.views
    photos_per_view = photos_per_view or recipe.photos_per_view
    if not lights:
        raise ValueError("no illumination to draw from; check hdri_manifest.json and the split")
    count = int(_choice(rng, recipe.person_count_weights))
    persons = [_sample_person(rng, recipe) for _ in range(count)]
    _place(rng, recipe, persons)
    has_backdrop = bool(rng.random() < recipe.backdrop_probability)
    scene_desc = {
        "seed": int(seed),
        "scene": int(scene),
        "attempt": int(attempt),
        "recipe": recipe.name,
        "render_seed": int(rng.integers(0, 2**31 - 1)),
        "persons": persons,
        "ground": {
            "albedo": _grey(rng, recipe.ground_albedo),
            "roughness": _u(rng, recipe.ground_roughness),
        },
        "backdrop": {
            "distance_m": _u(rng, recipe.backdrop_distance_m),
            "azimuth_deg": _u(rng, (-30.0, 30.0)),
            "albedo": _grey(rng, recipe.backdrop_albedo),
        } if has_backdrop else None,
    }
    # With a wall behind the group, cameras stay in front of it.
    azimuths = (max(recipe.azimuth_deg[0], -75.0), min(recipe.azimuth_deg[1], 75.0)) if has_backdrop else recipe.azimuth_deg
    scene_desc["views"] = [_sample_view(rng, recipe, lights, photos_per_view, azimuths) for _ in range(views)]
    return scene_desc


def _sample_person(rng: np.random.Generator, recipe: Recipe) -> dict:
    group = _choice(rng, recipe.age_group_weights)
    age = _u(rng, recipe.age_group_values[group])
    adult = group == "adult"
    phenotype = {
        "gender": float(rng.beta(0.7, 0.7)),  # most bodies clearly male or female, some between
        "age": age,
        "muscle": float(rng.beta(2.0, 2.0)) if adult else float(rng.uniform(0.3, 0.6)),
        "weight": float(rng.beta(2.0, 2.2)),
        "height": float(rng.beta(2.0, 2.0)),
        "proportions": float(rng.uniform(0.0, 0.6)),
    }
    family = _choice(rng, recipe.pose_weights)
    skin = SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.92, 1.08, 3)
    return {
        "age_group": group,
        "phenotype": {k: round(v, 5) for k, v in phenotype.items()},
        "pose_family": family,
        "pose_candidates": [sample_pose(rng, family) for _ in range(POSE_CANDIDATES)],
        "yaw_deg": _u(rng, (-35.0, 35.0)),
        "appearance": {
            "skin": _rgb(np.clip(skin, 0.02, 0.9)),
            "top": _garment_colour(rng),
            "bottom": _garment_colour(rng),
            "sleeves": _choice(rng, recipe.sleeve_weights),
            "legs": _choice(rng, recipe.leg_weights),
            "skirt": _garment_colour(rng) if rng.random() < recipe.skirt_probability else None,
            "hair": _rgb(HAIR_COLOURS[rng.choice(len(HAIR_COLOURS), p=HAIR_WEIGHTS)] * rng.uniform(0.85, 1.15, 3))
            if rng.random() < recipe.hair_probability else None,
            "cloth_roughness": _u(rng, (0.55, 0.95)),
        },
    }


def _place(rng: np.random.Generator, recipe: Recipe, persons: list[dict]) -> None:
    """Positions on the ground in a loose row across the front, left to right.

    The spacing uses a nominal footprint (0.3 m for adults, less for children); the body
    module checks the real footprints and the scene is redrawn if two still overlap.
    """
    x, previous = 0.0, None
    for person in persons:
        radius = 0.3 if person["age_group"] == "adult" else 0.22
        offset = 0.0
        if previous is not None:
            x += previous + radius + _u(rng, recipe.gap_m)
            offset = _u(rng, recipe.depth_spread_m) * float(rng.choice([-1, 1]))
        person["position_m"] = [x, offset]
        person["footprint_m"] = radius
        previous = radius
    centre = (persons[0]["position_m"][0] + persons[-1]["position_m"][0]) / 2
    for person in persons:
        person["position_m"][0] = round(person["position_m"][0] - centre, 5)
        person["position_m"][1] = round(person["position_m"][1], 5)


def _sample_view(rng: np.random.Generator, recipe: Recipe, lights: list[dict], photos: int, azimuths) -> dict:
    picks = rng.choice(len(lights), size=min(photos, len(lights)), replace=False)
    return {
        "azimuth_deg": _u(rng, azimuths),
        "elevation_deg": _u(rng, recipe.elevation_deg),
        "focal_mm": _u(rng, recipe.focal_mm),
        "sensor_mm": recipe.sensor_mm,
        "margin": _u(rng, recipe.framing_margin),
        "look_at_jitter": [float(v) for v in rng.uniform(-1, 1, 3) * recipe.look_at_jitter],
        "roll_deg": float(rng.normal(0.0, 2.0)),
        "photos": [
            {
                "illumination": lights[int(i)]["id"],
                "rotation_deg": _u(rng, (0.0, 360.0)),
                "strength": _u(rng, recipe.light_strength),
                "exposure_key": _u(rng, recipe.exposure_key),
            }
            for i in picks
        ],
    }


def _garment_colour(rng: np.random.Generator) -> list[float]:
    """A fabric colour: saturated, muted or neutral, as clothes come."""
    kind = rng.random()
    value = rng.uniform(0.03, 0.7) ** 1.3
    if kind < 0.3:  # neutral: black, grey, white, denim-ish greys
        return _rgb(np.full(3, value) * rng.uniform(0.95, 1.05, 3))
    hue = rng.uniform(0, 1)
    saturation = rng.uniform(0.5, 0.9) if kind < 0.65 else rng.uniform(0.15, 0.45)
    return _rgb(_hsv_to_rgb(hue, saturation, value))


def _hsv_to_rgb(h: float, s: float, v: float) -> np.ndarray:
    k = (np.array([5.0, 3.0, 1.0]) + h * 6.0) % 6.0
    return v - v * s * np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)


def _choice(rng: np.random.Generator, weights: dict[str, float]) -> str:
    keys = list(weights)
    p = np.array([weights[k] for k in keys], dtype=np.float64)
    return keys[int(rng.choice(len(keys), p=p / p.sum()))]


def _u(rng: np.random.Generator, bounds) -> float:
    return round(float(rng.uniform(*bounds)), 5)


def _grey(rng: np.random.Generator, bounds) -> list[float]:
    level = float(rng.uniform(*bounds))
    tint = rng.uniform(0.9, 1.1, 3)
    return _rgb(np.clip(level * tint, 0.0, 1.0))


def _rgb(values) -> list[float]:
    return [round(float(v), 4) for v in values]
