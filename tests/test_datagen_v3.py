"""datagen v3 with real (tiny) renders: prints are colour, not geometry."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.slow

RECIPE = Path(__file__).resolve().parents[1] / "blender_scenes" / "v3.toml"


@pytest.fixture(scope="module")
def lights(verified_lights):
    return verified_lights


def _factory(bodies, lights, tmp_path, resolution=96):
    from datagen.config import BuildConfig, RenderSettings
    from datagen.factory import SceneFactory
    from datagen.recipe import load_recipe

    text = RECIPE.read_text().replace("count_weights = { 1 = 0.40, 2 = 0.35, 3 = 0.25 }", "count_weights = { 1 = 1.0 }")
    for name in ("full_body", "knees_up", "head_shoulders"):
        text = re.sub(rf"^{name} = {{ weight = [0-9.]+", f"{name} = {{ weight = 0.0", text, flags=re.M)
    (tmp_path / "v3-waist.toml").write_text(text)
    config = BuildConfig(scenes=1, render=RenderSettings(resolution=resolution, samples=1, denoise=False))
    return SceneFactory(config, load_recipe(tmp_path / "v3-waist.toml"), lights, bodies=bodies)


def test_a_print_changes_the_photo_but_not_the_height_target(bodies, lights, tmp_path):
    from datagen.scene import Print
    from relief.core import height_target

    factory = _factory(bodies, lights, tmp_path)
    description, (person,) = factory.describe(4, views=2, photos_per_view=1)
    spec = description.persons[0]
    plain = dataclasses.replace(spec.materials["top"], print=None, pattern="solid", colour=(0.05, 0.05, 0.06))
    printed = dataclasses.replace(plain, print=Print("text", "TEAM CITY", ((0.9, 0.85, 0.1), (0.8, 0.05, 0.05)),
                                                     0.24, 0.15, 3))
    views = {}
    for name, top in (("plain", plain), ("printed", printed)):
        person_spec = dataclasses.replace(spec, materials={**spec.materials, "top": top})
        scene = dataclasses.replace(description, persons=(person_spec,))
        mesh = bodies.person(person_spec)
        assert (mesh.chest is not None) == (top.print is not None)
        views[name] = list(factory.renderer.render(scene, [mesh]))
    focal = description.views[0].camera.K[0][0]
    changed = []
    for plain_view, printed_view in zip(views["plain"], views["printed"]):
        np.testing.assert_array_equal(plain_view["depth"], printed_view["depth"])
        np.testing.assert_array_equal(plain_view["mask"], printed_view["mask"])
        mask = plain_view["mask"] > 0
        np.testing.assert_array_equal(height_target(plain_view["depth"], mask, focal),
                                      height_target(printed_view["depth"], mask, focal))
        difference = np.abs(plain_view["photos"][0].astype(int) - printed_view["photos"][0].astype(int)).max(axis=2)
        changed.append(int((difference > 40).sum()))
    # The print shows where the chest faces the camera, and only on the person.
    assert max(changed) > 20, changed


def test_lens_and_motion_blur_soften_the_photo_but_not_the_data_passes(bodies, lights, tmp_path):
    from datagen.config import BuildConfig, RenderSettings
    from datagen.factory import SceneFactory

    factory = _factory(bodies, lights, tmp_path)
    sharp_factory = SceneFactory(BuildConfig(scenes=1, render=RenderSettings(resolution=96, samples=8, denoise=True)),
                                 factory.recipe, lights, bodies=bodies)
    description, people = sharp_factory.describe(4, views=1, photos_per_view=1)
    (view,) = description.views
    renders = {}
    for name, camera in (("sharp", dataclasses.replace(view.camera, fstop=None, shake_deg=(0.0, 0.0), shutter=0.0)),
                         ("blurred", dataclasses.replace(view.camera, fstop=0.4, focus_m=0.5,
                                                         shake_deg=(2.0, -2.0), shutter=1.0))):
        scene = description.with_views((dataclasses.replace(view, camera=camera),))
        (renders[name],) = sharp_factory.renderer.render(scene, people)
    sharp, blurred = renders["sharp"], renders["blurred"]
    for key in ("depth", "mask", "normals", "albedo"):
        np.testing.assert_array_equal(sharp[key], blurred[key])

    def detail(photo):
        grey = photo.astype(float).mean(axis=2)
        return np.abs(np.diff(grey, axis=0)).mean() + np.abs(np.diff(grey, axis=1)).mean()
    assert detail(blurred["photos"][0]) < 0.8 * detail(sharp["photos"][0])


def test_an_occluder_in_front_is_kept_out_of_the_mask_and_the_target(bodies, lights, tmp_path):
    from datagen.cameras import frame_views
    from datagen.sampling import _sample_occluder
    from relief.core import height_target

    factory = _factory(bodies, lights, tmp_path)
    description, people = factory.describe(4, views=1, photos_per_view=1)
    (view,) = description.views
    # A sharp view from straight in front (azimuth 0: the persons face -y), a little above.
    shot = dataclasses.replace(view.shot, azimuth_deg=0.0, elevation_deg=8.0, look_at_jitter=(0.0, 0.0, 0.0),
                               fstop=None, shake_deg=(0.0, 0.0), shutter=0.0)
    framed = frame_views(description.with_views((dataclasses.replace(view, shot=shot, camera=None),)), people, 96)
    front = framed.views[0].camera
    counter = _sample_occluder(np.random.default_rng(3), factory.recipe, list(description.persons))
    counter = dataclasses.replace(counter, shape="counter", height_m=1.1)
    assert np.array(front.cam_to_world)[1, 3] < counter.position_m[1]  # the camera is in front of it
    scenes = {"open": framed, "hidden": dataclasses.replace(framed, props=framed.props + (counter,))}
    renders = {name: next(iter(factory.renderer.render(scene, people))) for name, scene in scenes.items()}
    shown, hidden = renders["open"]["mask"] > 0, renders["hidden"]["mask"] > 0
    assert not (hidden & ~shown).any()  # the counter adds nothing to the persons
    assert (shown & ~hidden).sum() > max(20, 0.03 * shown.sum())  # and hides a part of them
    focal = front.K[0][0]
    target = height_target(renders["hidden"]["depth"], hidden, focal)
    assert (target[~hidden] == 0).all()


def test_a_beard_follows_the_jaw_and_leaves_the_mouth_and_nose_free(bodies):
    from datagen.dressing import _face_regions
    from datagen.scene import Hair

    torch = bodies._torch
    phenotype = {k: torch.tensor([0.6], dtype=torch.float64)
                 for k in ("gender", "age", "muscle", "weight", "height", "proportions")}
    with torch.no_grad():
        pose = bodies._pose_matrices({"head": (0.0, 0.0, 0.0)})
        rest = bodies.model(pose_parameters=pose, phenotype_kwargs=phenotype)["rest_vertices"][0].numpy()
    topology = bodies.topology
    hair = Hair(style="short", length=0.7, volume_m=0.01, curl_m=0.0, extra="none", beard_m=0.01, headwear="none",
                seed=1)
    _, lips, _, beard = _face_regions(hair, rest, topology)
    mouth = topology.joint(rest, "mouth")
    centres = rest[beard].mean(axis=1) - mouth
    assert len(beard) > 100 and len(lips) > 10
    # Nothing on the lips or in front of the nose and the upper lip (above the mouth, near the middle).
    assert np.linalg.norm(centres, axis=1).min() > 0.012
    assert not ((np.abs(centres[:, 0]) < 0.035) & (centres[:, 2] > -0.012)).any()
    assert (centres[:, 2] < -0.03).sum() > 0.3 * len(beard)  # most of it on the chin and jaw


@pytest.mark.parametrize("style, volume_m", [("long_straight", 0.015), ("bob", 0.018), ("short", 0.009)])
def test_hair_is_one_closed_mass_without_card_edges(bodies, lights, style, volume_m):
    import trimesh

    from datagen.recipe import load_recipe
    from datagen.sampling import sample_scene

    spec = sample_scene(0, 1, load_recipe(RECIPE), lights).persons[0]
    length = {"long_straight": 0.2, "bob": 0.6, "short": 0.73}[style]
    hair = dataclasses.replace(spec.hair, style=style, length=length, volume_m=volume_m, curl_m=0.0, extra="none",
                               headwear="none")
    vertices, faces = bodies.person(dataclasses.replace(spec, hair=hair)).parts["hair"]
    mesh = trimesh.Trimesh(vertices, faces, process=False)  # as the renderer gets it
    # Closed: no boundary edge, where a card's edge would step down to what is behind it.
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert len(mesh.split(only_watertight=False)) <= 3  # one mass (and at most a strand or two apart)


def test_close_cropped_hair_lies_on_the_scalp_without_gaps(bodies, lights):
    import trimesh

    from datagen.recipe import load_recipe
    from datagen.sampling import sample_scene

    spec = sample_scene(0, 1, load_recipe(RECIPE), lights).persons[0]
    hair = dataclasses.replace(spec.hair, style="buzz", length=0.79, volume_m=0.003, curl_m=0.0, extra="none",
                               headwear="none")
    vertices, faces = bodies.person(dataclasses.replace(spec, hair=hair)).parts["hair"]
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    # One piece with a single outline (the hairline), not a set of cards.
    assert len(mesh.split(only_watertight=False)) == 1
    outline = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    loops = len(trimesh.graph.connected_components(mesh.edges_sorted[outline]))
    assert loops <= 2, loops


def test_eyes_have_an_iris_and_a_pupil_looking_forward(bodies, lights):
    from datagen.recipe import load_recipe
    from datagen.sampling import sample_scene

    spec = dataclasses.replace(sample_scene(0, 1, load_recipe(RECIPE), lights).persons[0], yaw_deg=0.0)
    parts = bodies.person(spec).parts
    assert {"eyes", "iris", "pupil"} <= set(parts) and spec.materials["pupil"].colour < spec.materials["eyes"].colour
    sclera, iris, pupil = (parts[name][0] for name in ("eyes", "iris", "pupil"))
    # Two eyes; the pupils in front (the body faces -y) of the irises, the irises of the whites.
    assert pupil[:, 0].min() < sclera[:, 0].mean() < pupil[:, 0].max()
    assert pupil[:, 1].mean() < iris[:, 1].mean() < sclera[:, 1].mean()
    assert len(parts["iris"][1]) > len(parts["pupil"][1]) > 8
    # The lash line hugs the eyes; the teeth sit behind the lips.
    assert {"lashline", "teeth", "tongue"} <= set(parts)
    lash = parts["lashline"][0]
    middle = sclera[:, 0].mean()
    eyes = np.stack([sclera[sclera[:, 0] < middle].mean(axis=0), sclera[sclera[:, 0] >= middle].mean(axis=0)])
    assert np.linalg.norm(lash[:, None] - eyes[None], axis=2).min(axis=1).max() < 0.03
    assert parts["teeth"][0][:, 1].mean() > parts["lips"][0][:, 1].mean()


def test_skin_texture_and_make_up_change_the_photo_but_not_the_target(bodies, lights, tmp_path):
    from datagen.scene import SkinLook

    factory = _factory(bodies, lights, tmp_path)
    description, (person,) = factory.describe(4, views=1, photos_per_view=1)
    spec = description.persons[0]
    plain = {part: dataclasses.replace(spec.materials[part], skin=None) for part in ("skin", "lips")}
    look = SkinLook(pore_scale_m=0.001, pore_depth=0.3, redness=0.4, freckles=0.5, roughness_variation=0.3, seed=5)
    textured = {"skin": dataclasses.replace(plain["skin"], skin=look),
                "lips": dataclasses.replace(plain["lips"], colour=(0.3, 0.02, 0.04), skin=look)}
    renders = {}
    for name, parts in (("plain", plain), ("textured", textured)):
        scene = dataclasses.replace(description, persons=(dataclasses.replace(spec, materials={**spec.materials,
                                                                                              **parts}),))
        renders[name] = next(iter(factory.renderer.render(scene, [person])))
    np.testing.assert_array_equal(renders["plain"]["depth"], renders["textured"]["depth"])
    np.testing.assert_array_equal(renders["plain"]["mask"], renders["textured"]["mask"])
    difference = np.abs(renders["plain"]["photos"][0].astype(int) - renders["textured"]["photos"][0].astype(int))
    assert (difference.max(axis=2) > 12).sum() > 10


def test_bystanders_stand_behind_the_group_outside_every_mask(bodies, lights, tmp_path):
    from datagen.recipe import load_recipe
    from datagen.sampling import sample_scene
    from datagen.scene import Bystander

    recipe = load_recipe(RECIPE)
    drawn = [sample_scene(0, scene, recipe, lights) for scene in range(40)]
    with_bystanders = [scene for scene in drawn if scene.bystanders]
    assert 4 <= len(with_bystanders) <= 24  # about 30% of scenes
    for scene in with_bystanders:
        back = max(p.position_m[1] for p in scene.persons)
        for bystander in scene.bystanders:
            y = scene.persons[bystander.source].position_m[1] + bystander.offset_m[1]
            assert y > back + 2.0
            if scene.backdrop is not None:
                assert y < scene.backdrop.distance_m

    factory = _factory(bodies, lights, tmp_path)
    description, people = factory.describe(4, views=1, photos_per_view=1)
    view = description.views[0]
    alone = dataclasses.replace(description, views=(dataclasses.replace(view, camera=view.camera),), bystanders=())
    # Somebody 3 m further from the camera than the person, 0.7 m to the side.
    away = np.array(description.persons[0].position_m) - np.array(view.camera.cam_to_world)[:2, 3]
    away /= np.linalg.norm(away)
    offset = 3.0 * away + 0.7 * np.array([-away[1], away[0]])
    crowd = dataclasses.replace(alone, bystanders=(Bystander(0, tuple(offset), 20.0),), backdrop=None)
    alone = dataclasses.replace(alone, backdrop=None)
    renders = {name: next(iter(factory.renderer.render(scene, people))) for name, scene in
               (("alone", alone), ("crowd", crowd))}
    np.testing.assert_array_equal(renders["alone"]["mask"], renders["crowd"]["mask"])
    person = renders["alone"]["mask"] > 0
    changed = (renders["alone"]["depth"] != renders["crowd"]["depth"]) & ~person
    assert changed.sum() > 20  # the bystander shows, behind the person and outside the mask
    assert np.median(renders["crowd"]["depth"][changed]) > 2.0 + np.median(renders["alone"]["depth"][person])


def test_hair_depth_is_one_region_without_steps(bodies, lights, tmp_path):
    from scipy import ndimage

    from datagen.cameras import frame_views

    factory = _factory(bodies, lights, tmp_path, resolution=128)
    description, _ = factory.describe(4, views=1, photos_per_view=1)
    spec = description.persons[0]
    volume = 0.018
    hair = dataclasses.replace(spec.hair, style="bob", length=0.6, volume_m=volume, curl_m=0.0, extra="none",
                               headwear="none", beard_m=0.0)
    spec = dataclasses.replace(spec, hair=hair)
    bald = dataclasses.replace(spec, hair=dataclasses.replace(hair, style="bald", volume_m=0.0, length=1.0))
    (view,) = description.views
    jumps = []
    for azimuth in (0.0, 60.0, 150.0):
        shot = dataclasses.replace(view.shot, azimuth_deg=azimuth, elevation_deg=5.0, framing="head_shoulders",
                                   subjects=(0,), cut=0.76, margin=1.0, roll_deg=0.0, look_at_jitter=(0.0, 0.0, 0.0),
                                   fstop=None, shake_deg=(0.0, 0.0), shutter=0.0)
        depth, framed = {}, None
        for name, person_spec in (("hair", spec), ("bald", bald)):
            scene = dataclasses.replace(description, persons=(person_spec,), props=(), backdrop=None,
                                        views=(dataclasses.replace(view, shot=shot, camera=None),))
            people = [bodies.person(person_spec)]
            # Both from the camera framed on the person with hair.
            framed = frame_views(scene, people, 128) if framed is None else dataclasses.replace(
                scene, views=framed.views)
            render = next(iter(factory.renderer.render(framed, people)))
            depth[name] = np.where(render["mask"] > 0, render["depth"], np.inf)
        person = np.isfinite(depth["hair"])
        on_hair = person & ~(depth["hair"] > depth["bald"] - 0.002)
        # One region (parted by an arm or the face at most), not cards with the body showing
        # between them.
        labels, _ = ndimage.label(on_hair)
        sizes = np.bincount(labels.ravel())[1:]
        assert (sizes >= 4).sum() <= 3, sizes
        # Pairs of 4-neighbours on the hair: no step (a card's edge over what is behind it).
        for a, b in ((np.s_[:-1], np.s_[1:]), (np.s_[:, :-1], np.s_[:, 1:])):
            both = on_hair[a] & on_hair[b]
            # (Taken on the hair before subtracting: the background's depth is infinite.)
            jumps.append(np.abs(depth["hair"][a][both] - depth["hair"][b][both]))
    jumps = np.concatenate(jumps)
    assert len(jumps) > 300
    # At 128 px a pixel spans about 6 mm, so a slope across the head's side steps a centimetre or two.
    assert np.quantile(jumps, 0.98) < 2 * volume, np.quantile(jumps, [0.5, 0.9, 0.98, 1])


def test_an_expression_moves_the_face_only(bodies):
    torch = bodies._torch
    phenotype = {k: torch.tensor([0.6], dtype=torch.float64)
                 for k in ("gender", "age", "muscle", "weight", "height", "proportions")}
    smile = {k: torch.tensor([v], dtype=torch.float64)
             for k, v in {"mouthSmileLeft": 0.9, "mouthSmileRight": 0.9, "jawOpen": 0.3}.items()}
    with torch.no_grad():
        neutral = bodies.model(phenotype_kwargs=phenotype)["vertices"][0].numpy()
        smiling = bodies.model(phenotype_kwargs=phenotype, facial_actions=smile)["vertices"][0].numpy()
    moved = np.linalg.norm(neutral - smiling, axis=1) > 0.001
    assert moved.sum() > 50
    # Only the face moves: every moved vertex near the mouth, none on the body.
    mouth = bodies.topology.joint(neutral, "mouth")
    assert np.linalg.norm(neutral[moved] - mouth, axis=1).max() < 0.12


def test_headwear_is_closed_and_beards_rise_from_the_skin(bodies, lights):
    import trimesh
    from scipy.spatial import cKDTree

    from datagen.recipe import load_recipe
    from datagen.sampling import sample_scene

    spec = sample_scene(0, 1, load_recipe(RECIPE), lights).persons[0]
    hair = dataclasses.replace(spec.hair, style="short", length=0.73, volume_m=0.01, extra="none", headwear="beanie",
                               beard_m=0.012)
    spec = dataclasses.replace(spec, hair=hair, phenotype={**spec.phenotype, "gender": 0.9})
    parts = bodies.person(spec).parts
    # The beanie is one piece with one rim (not the hair proxy's cards with cracks between them).
    beanie = trimesh.Trimesh(*parts["headwear"], process=True)
    assert len(beanie.split(only_watertight=False)) == 1
    rim = trimesh.grouping.group_rows(beanie.edges_sorted, require_count=1)
    assert len(trimesh.graph.connected_components(beanie.edges_sorted[rim])) == 1
    # The beard's outline lies on the skin; its middle stands off it by about its thickness.
    beard = trimesh.Trimesh(*parts["beard"], process=True)
    outline = np.unique(beard.edges_sorted[trimesh.grouping.group_rows(beard.edges_sorted, require_count=1)])
    skin = cKDTree(parts["skin"][0])
    off = skin.query(beard.vertices)[0]
    assert np.median(off[outline]) < 0.0015
    assert off.max() > 0.008


def test_a_shells_staircase_outline_is_straightened():
    from datagen.garments import cut_shell, smooth

    # A flat grid of triangles cut along a staircase of two-cell teeth (as a neckline cut
    # along a body's triangles is).
    n = 40
    y, x = np.mgrid[:n + 1, :n + 1]
    points = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1).astype(float) * 0.01
    faces = []
    for i in range(n):
        for j in range(n):
            if i < 20 + 2 * ((j // 2) % 2):  # rows below a toothed line
                a, b, c, d = i * (n + 1) + j, i * (n + 1) + j + 1, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1
                faces += [(a, b, d), (a, d, c)]
    shell = cut_shell(points, points, np.array(faces))
    smoothed = smooth(shell)
    edges = np.sort(np.concatenate([shell.faces[:, [0, 1]], shell.faces[:, [1, 2]], shell.faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    top = np.unique(unique[counts == 1])
    top = top[(shell.rest[top, 1] > 0.15) & (shell.rest[top, 0] > 0.05) & (shell.rest[top, 0] < 0.35)]
    before, after = np.ptp(shell.posed[top, 1]), np.ptp(smoothed.posed[top, 1])
    assert before >= 0.019 and after < 0.3 * before, (before, after)
