"""Scene sampling: (seed, scene index, recipe, lights) -> a :class:`datagen.scene.Scene`.

Sample first, render second: everything random about a scene is drawn here, from a numpy
generator seeded by ``(seed, scene index, attempt)`` only, so scene k is the same whatever
else is built, and the Blender side is a deterministic function of the description.
Pure Python: no bpy, no torch.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from datagen.poses import sample_pose
from datagen.recipe import Recipe
from datagen.scene import (
    Backdrop,
    Bystander,
    Garment,
    Ground,
    Hair,
    Light,
    Material,
    Person,
    PhotoLight,
    Print,
    Prop,
    Scene,
    Shot,
    SkinLook,
    View,
)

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
    ground = Ground(recipe.ground.size_m, _surface(rng, recipe.ground.albedo, _u(rng, recipe.ground.roughness),
                                                   recipe.ground.patterns, recipe.ground.pattern_scale_m))
    backdrop = None
    if has_backdrop:
        wall = recipe.backdrop
        distance, azimuth = _u(rng, wall.distance_m), _u(rng, wall.azimuth_deg)
        corner = int(rng.choice([-1, 1])) if rng.random() < wall.corner_probability else 0
        backdrop = Backdrop(wall.size_m, distance, azimuth, _surface(rng, wall.albedo, wall.roughness, wall.patterns,
                                                                     wall.pattern_scale_m),
                            corner_side=corner, corner_distance_m=_u(rng, wall.distance_m) if corner else 0.0)
    props = _sample_props(rng, recipe, persons)
    camera = recipe.camera
    # With a wall behind the group, cameras stay in front of it.
    limit = camera.azimuth_limit_with_backdrop_deg
    azimuths = (
        (max(camera.azimuth_deg[0], -limit), min(camera.azimuth_deg[1], limit)) if has_backdrop else camera.azimuth_deg
    )
    sampled_views = tuple(
        _sample_view(rng, recipe, lights, photos_per_view, azimuths, len(persons)) for _ in range(views)
    )
    if recipe.occluders is not None and rng.random() < recipe.occluders.probability:  # v3; drawn last
        props = props + (_sample_occluder(rng, recipe, persons),)
    bystanders = ()
    if recipe.bystanders is not None and rng.random() < recipe.bystanders.probability:  # v3; drawn last
        bystanders = _sample_bystanders(rng, recipe, persons, backdrop)
    return Scene(seed=int(seed), scene=int(scene), attempt=int(attempt), recipe=recipe.name, render_seed=render_seed,
                 persons=tuple(persons), ground=ground, backdrop=backdrop, views=sampled_views, props=props,
                 bystanders=bystanders)


def _surface(rng: np.random.Generator, albedo, roughness: float, patterns: dict, scale) -> Material:
    """A ground or wall material: a grey-tinted colour, a pattern with a darker or lighter second colour."""
    colour = _grey(rng, albedo)
    pattern = _choice(rng, patterns)
    tint = {"grass": (0.35, 0.6, 0.2), "wood": (0.75, 0.5, 0.3), "brick": (0.7, 0.35, 0.25)}.get(pattern)
    if tint is not None:
        colour = _rgb(np.clip(np.array(tint) * np.mean(colour) * 2.0 * rng.uniform(0.8, 1.2, 3), 0, 1))
    second = _rgb(np.clip(np.array(colour) * rng.uniform(0.5, 1.4), 0, 1))
    return Material(colour, roughness, pattern=pattern, pattern_colour=second, pattern_scale_m=_u(rng, scale),
                    pattern_angle_deg=_u(rng, (0.0, 90.0)))


def _sample_props(rng: np.random.Generator, recipe: Recipe, persons: list[Person]) -> tuple[Prop, ...]:
    """Boxes and columns around and behind the group, clear of every person's footprint."""
    props_recipe = recipe.props
    count = int(rng.integers(int(props_recipe.count[0]), int(props_recipe.count[1]) + 1))
    props = []
    for _ in range(count):
        shape = _choice(rng, props_recipe.shape_weights)
        width, height = _u(rng, props_recipe.width_m), _u(rng, props_recipe.height_m)
        depth = width if shape == "column" else _u(rng, props_recipe.width_m)
        angle = np.radians(_u(rng, props_recipe.angle_deg))
        distance = _u(rng, props_recipe.distance_m)
        position = (round(float(distance * np.sin(angle)), 5), round(float(distance * np.cos(angle)), 5))
        reach = np.hypot(width, depth) / 2 + props_recipe.clearance_m
        if all(np.hypot(position[0] - p.position_m[0], position[1] - p.position_m[1]) > reach + p.footprint_m
               for p in persons):
            props.append(Prop(shape, position, width, depth, height, _u(rng, (0.0, 360.0)),
                              Material(_grey(rng, props_recipe.albedo), _u(rng, props_recipe.roughness))))
    return tuple(props)


def _sample_occluder(rng: np.random.Generator, recipe: Recipe, persons: list[Person]) -> Prop:
    """A table, railing or counter across the front of the group (the persons face -y), a
    gap in front of the nearest footprint, as wide as the group and more."""
    occluders = recipe.occluders
    kind = _choice(rng, occluders.kind_weights)
    left = min(p.position_m[0] - p.footprint_m for p in persons)
    right = max(p.position_m[0] + p.footprint_m for p in persons)
    front = min(p.position_m[1] - p.footprint_m for p in persons)
    depth = {"table": rng.uniform(0.6, 0.9), "railing": 0.06, "counter": rng.uniform(0.4, 0.6)}[kind]
    width = (right - left) + rng.uniform(0.4, 2.0 if kind == "railing" else 1.0)
    centre = ((left + right) / 2 + rng.uniform(-0.2, 0.2), front - _u(rng, occluders.gap_m) - depth / 2)
    colour = _grey(rng, occluders.albedo)
    if kind != "railing" and rng.random() < 0.6:  # wood
        colour = _rgb(np.clip(np.array([0.55, 0.35, 0.2]) * rng.uniform(0.4, 1.2) * rng.uniform(0.9, 1.1, 3), 0, 1))
    return Prop(kind, (round(float(centre[0]), 5), round(float(centre[1]), 5)), float(width), float(depth),
                _u(rng, occluders.height_m[kind]), _u(rng, (-8.0, 8.0)),
                Material(colour, _u(rng, occluders.roughness)))


def _sample_person(rng: np.random.Generator, recipe: Recipe) -> dict:
    """A person's draws as keyword arguments of :class:`Person` (placement comes later)."""
    persons = recipe.persons
    group = _choice(rng, persons.age_group_weights)
    age = _u(rng, persons.age_range(group))
    adult = group == "adult"
    draws = persons.phenotype
    phenotype = {
        "gender": float(rng.beta(*draws["gender_beta"])),
        "age": age,
        "muscle": float(rng.beta(*draws["muscle_beta"])) if adult else float(rng.uniform(*draws["young_muscle"])),
        "weight": float(rng.beta(*draws["weight_beta"])),
        "height": float(rng.beta(*draws["height_beta"])),
        "proportions": float(rng.uniform(*draws["proportions"])),
    }
    family = _choice(rng, persons.pose_weights)
    pose_candidates = tuple(sample_pose(rng, family) for _ in range(POSE_CANDIDATES))
    top = _sample_garment(rng, recipe, "top")
    bottom = _sample_garment(rng, recipe, "bottom", over=top)
    hair = _sample_hair(rng, recipe, man=adult and phenotype["gender"] > 0.5)
    person = {"age_group": group, "phenotype": {k: round(v, 5) for k, v in phenotype.items()}, "pose_family": family,
            "pose_candidates": pose_candidates, "yaw_deg": _u(rng, persons.yaw_deg), "top": top, "bottom": bottom,
            "hair": hair, "materials": _sample_materials(rng, recipe, top, bottom, hair,
                                                          woman=group != "child" and phenotype["gender"] < 0.5)}
    if recipe.faces is not None:  # v3; drawn last
        person["expression"] = _sample_expression(rng, recipe)
    return person


def _sample_expression(rng: np.random.Generator, recipe: Recipe) -> dict[str, float]:
    """An expression's facial actions and their weights (anny's names)."""
    expressions = recipe.faces.expressions
    entry = expressions[_choice(rng, {name: spec["weight"] for name, spec in expressions.items()})]
    actions = {}
    for names, bounds in entry["actions"].items():
        value = _u(rng, bounds)
        for name in names.split("+"):
            actions[name] = value
    return {name: value for name, value in actions.items() if value > 0}


def _sample_garment(rng: np.random.Generator, recipe: Recipe, layer: str, *, over: Garment | None = None) -> Garment:
    """A top, or a bottom to go under ``over`` (bare legs under a dress)."""
    garments = recipe.garments
    table = garments.tops if layer == "top" else garments.bottoms
    kind = _choice(rng, {name: entry["weight"] for name, entry in table.items()})
    entry = table[kind]
    if layer == "top":
        sleeves, legs, flare, long = entry["sleeves"], "", 0.0, _u(rng, entry["long"])
        collar = _u(rng, entry["collar_m"])
    else:
        sleeves, legs, flare, collar = "", entry["legs"], _u(rng, entry["flare_m"]), 0.0
        long = _u(rng, garments.skirt_length) if legs == "skirt" else 0.0
        if over is not None and over.kind == "dress":
            kind, legs = "bare", "bare"
    return Garment(layer=layer, kind=kind, sleeves=sleeves, legs=legs, ease_m=_u(rng, entry["ease_m"]), flare_m=flare,
                   drape_m=_u(rng, entry["drape_m"]), drape_count=_u(rng, garments.drape_count), collar_m=collar,
                   long=long, bend_m=_u(rng, garments.bend_m), wavelength_m=_u(rng, garments.fold_wavelength_m),
                   wrinkle_m=_u(rng, garments.wrinkle_m), hem_m=_u(rng, garments.hem_ridge_m),
                   seed=int(rng.integers(0, 2**31 - 1)), base_offset_m=garments.base_offset_m)


def _sample_hair(rng: np.random.Generator, recipe: Recipe, *, man: bool) -> Hair:
    hair = recipe.hair
    style = _choice(rng, {name: entry["weight"] for name, entry in hair.styles.items()})
    entry = hair.styles[style]
    beard = _u(rng, hair.beard_m) if man and rng.random() < hair.beard_probability else 0.0
    return Hair(style=style, length=_u(rng, entry["length"]), volume_m=_u(rng, entry["volume_m"]),
                curl_m=_u(rng, entry["curl_m"]), extra=entry["extra"], beard_m=beard,
                headwear=_choice(rng, hair.headwear_weights), seed=int(rng.integers(0, 2**31 - 1)),
                held=_choice(rng, hair.held_weights), held_side=str(rng.choice(["L", "R"])))


def _sample_materials(rng: np.random.Generator, recipe: Recipe, top: Garment, bottom: Garment, hair: Hair, *,
                      woman: bool = False) -> dict:
    """Every part's material: skin tone, fabrics with patterns, hair colour for hair, brows and beard."""
    materials = recipe.materials
    skin_colour = np.clip(SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(*materials.skin_jitter, 3), 0.02, 0.9)
    skin = Material(_rgb(skin_colour), materials.skin_roughness, materials.skin_subsurface,
                    materials.skin_subsurface_radius, materials.skin_subsurface_scale_m)
    hair_colour = _rgb(np.clip(HAIR_COLOURS[rng.choice(len(HAIR_COLOURS), p=HAIR_WEIGHTS)]
                               * rng.uniform(*materials.hair_jitter, 3), 0, 1))
    hair_material = Material(hair_colour, materials.hair_roughness)
    parts = {
        "skin": skin,
        "lips": Material(
            _rgb(skin_colour * np.array(materials.lip_tint)),
            materials.skin_roughness * 0.7,
            materials.skin_subsurface,
            materials.skin_subsurface_radius,
            materials.skin_subsurface_scale_m,
        ),
        "eyes": Material(materials.eye_colour, materials.eye_roughness),
        "brows": hair_material,
        "hair": hair_material,
        "beard": hair_material,
        "top": _fabric(rng, recipe),
        "bottom": _fabric(rng, recipe, denim_bias=bottom.legs in ("long", "capri", "shorts")),
        "headwear": _fabric(rng, recipe),
        "held": _fabric(rng, recipe),
    }
    shoe = np.array(parts["bottom"].colour) * materials.shoe_darkening
    parts["shoes"] = Material(_rgb(shoe), materials.shoe_roughness)
    # Eyes: the recipe's sclera ("eyes"), an iris of a common colour and a black pupil, glossy.
    parts["iris"] = Material(_rgb(IRIS_COLOURS[int(rng.integers(len(IRIS_COLOURS)))] * rng.uniform(0.8, 1.2)), 0.1)
    parts["pupil"] = Material((0.01, 0.01, 0.012), 0.05)
    # The mouth's inside and the lash line: fixed colours (no draws, so every recipe keeps
    # its random sequence); lashes are dark whatever the hair's colour.
    parts["teeth"] = Material((0.7, 0.66, 0.56), 0.25)
    parts["tongue"] = Material(_rgb(np.clip(skin_colour * np.array([1.1, 0.55, 0.55]), 0, 1)), 0.35)
    parts["lashline"] = Material(_rgb(np.minimum(np.array(hair_colour) * 0.5, 0.04) + 0.005), 0.4)
    # Recipe v3's prints draw their numbers last, so that a recipe without them keeps every
    # other draw of v2.
    if recipe.prints is not None and rng.random() < recipe.prints.probability:
        parts["top"] = replace(parts["top"], print=_sample_print(rng, recipe, parts["top"]))
    if recipe.skin is not None:
        _sample_skin(rng, recipe, parts, woman=woman)
    return parts


def _sample_skin(rng: np.random.Generator, recipe: Recipe, parts: dict, *, woman: bool) -> None:
    """Recipe v3's skin texture, make-up and shoe colours, in place (drawn after everything else)."""
    skin = recipe.skin
    look = SkinLook(pore_scale_m=_u(rng, skin.pore_scale_m), pore_depth=_u(rng, skin.pore_depth),
                    redness=_u(rng, skin.redness),
                    freckles=_u(rng, skin.freckles) if rng.random() < skin.freckle_probability else 0.0,
                    roughness_variation=_u(rng, skin.roughness_variation), seed=int(rng.integers(0, 2**31 - 1)))
    parts["skin"] = replace(parts["skin"], skin=look)
    lips = replace(parts["lips"], skin=replace(look, freckles=0.0))
    if woman and rng.random() < skin.makeup_probability:
        # A lipstick: a red to pink to brown of its own, glossier than lips.
        colour = _hsv_to_rgb(rng.uniform(-0.05, 0.05) % 1.0, rng.uniform(0.5, 0.9), _u(rng, skin.lipstick_value))
        lips = replace(lips, colour=_rgb(colour), roughness=lips.roughness * 0.6, subsurface=0.0)
    parts["lips"] = lips
    if rng.random() < skin.shoe_colour_probability:
        colour = _garment_colour(rng, recipe.materials)
        parts["shoes"] = replace(parts["shoes"], colour=colour)


def _sample_bystanders(rng: np.random.Generator, recipe: Recipe, persons: list[Person],
                       backdrop: Backdrop | None) -> tuple[Bystander, ...]:
    """People in the background: copies of the scene's persons behind the group (+y), in
    front of a wall if there is one; none when the wall leaves no room."""
    spec = recipe.bystanders
    back = max(p.position_m[1] + p.footprint_m for p in persons)
    room = spec.behind_m[1] if backdrop is None else min(spec.behind_m[1], backdrop.distance_m - back - 0.6)
    count = int(rng.integers(int(spec.count[0]), int(spec.count[1]) + 1))
    bystanders = []
    for _ in range(count):
        source = int(rng.integers(len(persons)))
        behind, across, yaw = _u(rng, spec.behind_m), _u(rng, spec.across_m), _u(rng, (-180.0, 180.0))
        if behind > room:
            continue
        x, y = persons[source].position_m
        offset = (across - x, back + behind - y)
        bystanders.append(Bystander(source, (round(float(offset[0]), 5), round(float(offset[1]), 5)), float(yaw)))
    return tuple(bystanders)


# Iris colours (linear RGB): dark and light brown, hazel, green, grey, blue.
IRIS_COLOURS = np.array([(0.05, 0.025, 0.012), (0.13, 0.06, 0.025), (0.16, 0.12, 0.04), (0.08, 0.12, 0.05),
                         (0.16, 0.17, 0.17), (0.09, 0.16, 0.28)])

WORDS = ("RUN", "CITY", "TEAM", "LOVE", "NORTH", "WILD", "CLUB", "FREE", "SURF", "ROCK", "GAME", "TOUR", "CREW",
         "BASIC", "ORIGINAL", "ATHLETIC", "VINTAGE", "SUMMER", "NEW YORK", "PARIS", "TOKYO", "BERLIN", "COLLEGE")


def _sample_print(rng: np.random.Generator, recipe: Recipe, fabric: Material) -> Print:
    """A print on a top: its kind, words, inks that stand out from the fabric, size and place."""
    prints = recipe.prints
    kind = _choice(rng, prints.kind_weights)
    if kind == "number":
        text = str(int(rng.integers(0, 100)))
    elif kind == "logo":
        text = "".join(chr(int(c)) for c in rng.integers(65, 91, int(rng.integers(1, 4))))
    else:
        words = [WORDS[int(i)] for i in rng.choice(len(WORDS), int(rng.integers(1, 3)), replace=False)]
        text = " ".join(words) if rng.random() < 0.6 else "".join(
            chr(int(c)) for c in rng.integers(65, 91, int(rng.integers(3, 9))))
    base = float(np.mean(fabric.colour))
    inks = []
    for _ in range(int(rng.integers(1, 4))):
        # Light ink on dark fabric and dark on light, with a hue of its own.
        value = _u(rng, prints.ink_value)
        value = value if base < 0.2 else 1.0 - value
        inks.append(_rgb(_hsv_to_rgb(rng.uniform(0, 1), rng.uniform(0, 0.9), max(0.03, min(0.95, value)))))
    return Print(kind=kind, text=text, ink=tuple(inks), width_m=_u(rng, prints.width_m),
                 below_shoulders_m=_u(rng, prints.height_below_shoulders_m), seed=int(rng.integers(0, 2**31 - 1)))


def _fabric(rng: np.random.Generator, recipe: Recipe, *, denim_bias: bool = False) -> Material:
    """A fabric: a garment colour, a pattern with a second colour, its scale and turn."""
    materials = recipe.materials
    weights = dict(materials.patterns)
    if not denim_bias:
        weights.pop("denim", None)
    pattern = _choice(rng, weights)
    colour, second = _garment_colour(rng, materials), _garment_colour(rng, materials)
    if pattern == "denim":  # indigo warp, white weft
        colour = _rgb(np.array([0.04, 0.07, 0.16]) * rng.uniform(0.6, 1.8) * rng.uniform(0.9, 1.1, 3))
        second = _rgb(np.clip(np.array(colour) * 2.5 + 0.05, 0, 1))
    elif pattern == "knit":
        second = _rgb(np.array(colour) * 0.7)
    return Material(colour, _u(rng, materials.cloth_roughness), pattern=pattern, pattern_colour=second,
                    pattern_scale_m=_u(rng, materials.pattern_scale_m), pattern_angle_deg=_u(rng, (0.0, 180.0)))


def _place(rng: np.random.Generator, recipe: Recipe, drawn: list[dict]) -> list[Person]:
    """Positions on the ground in a loose row across the front, left to right.

    The spacing uses the recipe's nominal footprint (smaller for the young); the body
    module checks the real footprints and the scene is redrawn if two still overlap.
    """
    x, previous, placed = 0.0, None, []
    for person in drawn:
        radius = recipe.persons.footprint_m["adult" if person["age_group"] == "adult" else "young"]
        offset = 0.0
        if previous is not None:
            x += previous + radius + _u(rng, recipe.persons.gap_m)
            offset = _u(rng, recipe.persons.depth_spread_m) * float(rng.choice([-1, 1]))
        placed.append((x, offset, radius))
        previous = radius
    centre = (placed[0][0] + placed[-1][0]) / 2
    return [Person(**person, position_m=(round(x - centre, 5), round(offset, 5)), footprint_m=radius)
            for person, (x, offset, radius) in zip(drawn, placed)]


def _sample_view(rng: np.random.Generator, recipe: Recipe, lights: list[Light], photos: int, azimuths,
                 persons: int) -> View:
    camera, light_recipe = recipe.camera, recipe.lights
    name = _choice(rng, {k: f.weight for k, f in recipe.framings.items()})
    framing = recipe.framings[name]
    subjects = tuple(range(persons)) if framing.persons == "all" else (int(rng.integers(persons)),)
    lens = _choice(rng, camera.lens_weights)
    front = rng.random() < camera.front_probability
    span = (
        (max(azimuths[0], camera.front_azimuth_deg[0]), min(azimuths[1], camera.front_azimuth_deg[1]))
        if front
        else azimuths
    )
    shot = Shot(
        framing=name,
        subjects=subjects,
        cut=framing.cut,
        lens=lens,
        azimuth_deg=_u(rng, span),
        elevation_deg=_u(rng, framing.elevation_deg),
        focal_mm=_u(rng, camera.lenses[lens]["focal_mm"]),
        sensor_mm=camera.sensor_mm,
        margin=_u(rng, framing.margin),
        look_at_jitter=tuple(float(v) for v in rng.uniform(-1, 1, 3) * camera.look_at_jitter),
        roll_deg=float(rng.normal(0.0, camera.roll_sd_deg)),
        min_height_m=camera.min_height_m,
        clip_m=camera.clip_m,
    )
    picks = rng.choice(len(lights), size=min(photos, len(lights)), replace=False)
    photo_lights = tuple(
        PhotoLight(light=lights[int(i)], rotation_deg=_u(rng, (0.0, 360.0)), strength=_u(rng, light_recipe.strength),
                   exposure_key=_u(rng, light_recipe.exposure_key))
        for i in picks
    )
    blur = recipe.blur
    if blur is not None:  # recipe v3; its draws come last so that v2 recipes keep theirs
        fstop = _u(rng, blur.fstop) if rng.random() < blur.dof_probability else None
        shaken = rng.random() < blur.shake_probability
        shake = tuple(float(v) for v in rng.uniform(-1, 1, 2) * _u(rng, blur.shake_deg))
        shutter = _u(rng, blur.shutter)
        shot = replace(shot, fstop=fstop, shake_deg=shake if shaken else (0.0, 0.0), shutter=shutter if shaken else 0.0)
    return View(shot=shot, photos=photo_lights)


def _garment_colour(rng: np.random.Generator, materials) -> tuple[float, float, float]:
    """A fabric colour: neutral, saturated or muted, as clothes come (shares in the recipe)."""
    kind = rng.random()
    value = rng.uniform(*materials.garment_value) ** 1.3
    if kind < materials.neutral_share:  # black, grey, white
        return _rgb(np.full(3, value) * rng.uniform(0.95, 1.05, 3))
    hue = rng.uniform(0, 1)
    vivid = kind < materials.neutral_share + materials.saturated_share
    saturation = rng.uniform(*(materials.saturation_vivid if vivid else materials.saturation_muted))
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
