"""Scene sampling: (seed, scene index, recipe, lights) -> a :class:`datagen.scene.Scene`.

Sample first, render second: everything random about a scene is drawn here, from a numpy
generator seeded by ``(seed, scene index, attempt)`` only, so scene k is the same whatever
else is built, and the Blender side is a deterministic function of the description.
Pure Python: no bpy, no torch.
"""

from __future__ import annotations

import numpy as np

from datagen.poses import sample_pose
from datagen.recipe import Recipe
from datagen.scene import Backdrop, Ground, Light, Material, Person, PhotoLight, Scene, Shot, View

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


def sample_scene(seed: int, scene: int, recipe: Recipe, lights: list[Light], *, views: int | None = None,
                 photos_per_view: int | None = None, attempt: int = 0) -> Scene:
    """The description of one scene, its cameras not yet placed (see :func:`datagen.cameras.frame_views`).

    Args:
        seed: the dataset seed.
        scene: the scene index.
        recipe: what to draw from.
        lights: the resolved lights allowed for this scene (for example the train split).
        views, photos_per_view: override the recipe's counts.
        attempt: retry number; a failed scene is redrawn with ``attempt + 1``.
    """
    rng = scene_rng(seed, scene, attempt)
    views = views or recipe.camera.views
    photos_per_view = photos_per_view or recipe.lights.per_view
    if not lights:
        raise ValueError("no illumination to draw from; check hdri_manifest.json and the split")
    count = int(_choice(rng, recipe.persons.count_weights))
    drawn = [_sample_person(rng, recipe) for _ in range(count)]
    persons = _place(rng, recipe, drawn)
    has_backdrop = bool(rng.random() < recipe.backdrop.probability)
    render_seed = int(rng.integers(0, 2**31 - 1))
    ground = Ground(recipe.ground.size_m, Material(_grey(rng, recipe.ground.albedo), _u(rng, recipe.ground.roughness)))
    backdrop = None
    if has_backdrop:
        distance, azimuth = _u(rng, recipe.backdrop.distance_m), _u(rng, recipe.backdrop.azimuth_deg)
        backdrop = Backdrop(recipe.backdrop.size_m, distance, azimuth,
                            Material(_grey(rng, recipe.backdrop.albedo), recipe.backdrop.roughness))
    camera = recipe.camera
    # With a wall behind the group, cameras stay in front of it.
    limit = camera.azimuth_limit_with_backdrop_deg
    azimuths = (max(camera.azimuth_deg[0], -limit), min(camera.azimuth_deg[1], limit)) if has_backdrop else camera.azimuth_deg
    sampled_views = tuple(_sample_view(rng, recipe, lights, photos_per_view, azimuths) for _ in range(views))
    return Scene(seed=int(seed), scene=int(scene), attempt=int(attempt), recipe=recipe.name, render_seed=render_seed,
                 persons=tuple(persons), ground=ground, backdrop=backdrop, views=sampled_views)


def _sample_person(rng: np.random.Generator, recipe: Recipe) -> dict:
    """A person's draws as keyword arguments of :class:`Person` (placement comes later)."""
    persons, materials = recipe.persons, recipe.materials
    group = _choice(rng, persons.age_group_weights)
    age = _u(rng, persons.age_range(group))
    adult = group == "adult"
    phenotype = {
        "gender": float(rng.beta(0.7, 0.7)),  # most bodies clearly male or female, some between
        "age": age,
        "muscle": float(rng.beta(2.0, 2.0)) if adult else float(rng.uniform(0.3, 0.6)),
        "weight": float(rng.beta(2.0, 2.2)),
        "height": float(rng.beta(2.0, 2.0)),
        "proportions": float(rng.uniform(0.0, 0.6)),
    }
    family = _choice(rng, persons.pose_weights)
    skin = SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.92, 1.08, 3)
    pose_candidates = tuple(sample_pose(rng, family) for _ in range(POSE_CANDIDATES))
    yaw = _u(rng, persons.yaw_deg)
    top, bottom = _garment_colour(rng), _garment_colour(rng)
    sleeves, legs = _choice(rng, persons.sleeve_weights), _choice(rng, persons.leg_weights)
    skirt = _garment_colour(rng) if rng.random() < persons.skirt_probability else None
    hair = (_rgb(HAIR_COLOURS[rng.choice(len(HAIR_COLOURS), p=HAIR_WEIGHTS)] * rng.uniform(0.85, 1.15, 3))
            if rng.random() < persons.hair_probability else None)
    cloth = _u(rng, materials.cloth_roughness)
    parts = {
        "skin": Material(_rgb(np.clip(skin, 0.02, 0.9)), materials.skin_roughness, materials.skin_subsurface,
                         materials.skin_subsurface_radius, materials.skin_subsurface_scale_m),
        "eyes": Material(materials.eye_colour, materials.eye_roughness),
        "top": Material(top, cloth),
        "bottom": Material(bottom, cloth),
        "shoes": Material(_rgb(np.array(bottom) * materials.shoe_darkening), materials.shoe_roughness),
    }
    if skirt is not None:
        parts["skirt"] = Material(skirt, cloth)
    if hair is not None:
        parts["hair"] = Material(hair, materials.hair_roughness)
    return {"age_group": group, "phenotype": {k: round(v, 5) for k, v in phenotype.items()}, "pose_family": family,
            "pose_candidates": pose_candidates, "yaw_deg": yaw, "sleeves": sleeves, "legs": legs,
            "skirt": skirt is not None, "hair": hair is not None, "materials": parts}


def _place(rng: np.random.Generator, recipe: Recipe, drawn: list[dict]) -> list[Person]:
    """Positions on the ground in a loose row across the front, left to right.

    The spacing uses a nominal footprint (0.3 m for adults, less for children); the body
    module checks the real footprints and the scene is redrawn if two still overlap.
    """
    x, previous, placed = 0.0, None, []
    for person in drawn:
        radius = 0.3 if person["age_group"] == "adult" else 0.22
        offset = 0.0
        if previous is not None:
            x += previous + radius + _u(rng, recipe.persons.gap_m)
            offset = _u(rng, recipe.persons.depth_spread_m) * float(rng.choice([-1, 1]))
        placed.append((x, offset, radius))
        previous = radius
    centre = (placed[0][0] + placed[-1][0]) / 2
    return [Person(**person, position_m=(round(x - centre, 5), round(offset, 5)), footprint_m=radius)
            for person, (x, offset, radius) in zip(drawn, placed)]


def _sample_view(rng: np.random.Generator, recipe: Recipe, lights: list[Light], photos: int, azimuths) -> View:
    camera, light_recipe = recipe.camera, recipe.lights
    picks = rng.choice(len(lights), size=min(photos, len(lights)), replace=False)
    shot = Shot(
        azimuth_deg=_u(rng, azimuths),
        elevation_deg=_u(rng, camera.elevation_deg),
        focal_mm=_u(rng, camera.focal_mm),
        sensor_mm=camera.sensor_mm,
        margin=_u(rng, camera.framing_margin),
        look_at_jitter=tuple(float(v) for v in rng.uniform(-1, 1, 3) * camera.look_at_jitter),
        roll_deg=float(rng.normal(0.0, camera.roll_sd_deg)),
        min_height_m=camera.min_height_m,
        clip_m=camera.clip_m,
    )
    photo_lights = tuple(
        PhotoLight(light=lights[int(i)], rotation_deg=_u(rng, (0.0, 360.0)), strength=_u(rng, light_recipe.strength),
                   exposure_key=_u(rng, light_recipe.exposure_key))
        for i in picks
    )
    return View(shot=shot, photos=photo_lights)


def _garment_colour(rng: np.random.Generator) -> tuple[float, float, float]:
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


def _grey(rng: np.random.Generator, bounds) -> tuple[float, float, float]:
    level = float(rng.uniform(*bounds))
    tint = rng.uniform(0.9, 1.1, 3)
    return _rgb(np.clip(level * tint, 0.0, 1.0))


def _rgb(values) -> tuple[float, float, float]:
    return tuple(round(float(v), 4) for v in values)
