"""Scene sampling, recipes and the light manifest: deterministic, pure Python, checked."""

import json
from pathlib import Path

import numpy as np
import pytest

from datagen.config import BuildConfig
from datagen.lights import resolve_lights, verify_files
from datagen.poses import JOINT_LIMITS, POSE_FAMILIES, sample_pose
from datagen.recipe import load_recipe, recipe_sha256
from datagen.sampling import sample_scene
from relief.manifest import ManifestError, load_manifest


@pytest.fixture(scope="module")
def recipe():
    return load_recipe("default")


@pytest.fixture(scope="module")
def lights():
    return resolve_lights(load_manifest(), {}, split="train")


def test_scene_depends_on_seed_and_index_only(recipe, lights):
    a = sample_scene(7, 3, recipe, lights)
    b = sample_scene(7, 3, recipe, lights)
    assert a == b and a.to_json() == b.to_json()
    assert json.loads(json.dumps(a.to_json())) == a.to_json()  # plain JSON types
    assert sample_scene(7, 4, recipe, lights) != a
    assert sample_scene(8, 3, recipe, lights) != a
    assert sample_scene(7, 3, recipe, lights, attempt=1) != a
    # How many scenes a build holds does not enter: a shard split sees the same scene 3.
    shard = BuildConfig(scenes=10, seed=7, shard_index=1, shard_count=2)
    assert 3 in shard.my_scenes() and sample_scene(shard.seed, 3, recipe, lights) == a


def test_recipe_distributions(recipe, lights):
    scenes = [sample_scene(0, k, recipe, lights) for k in range(300)]
    counts = np.bincount([len(s.persons) for s in scenes], minlength=4)[1:] / 300
    np.testing.assert_allclose(counts, [0.40, 0.35, 0.25], atol=0.08)
    persons = [p for s in scenes for p in s.persons]
    groups = {g: sum(p.age_group == g for p in persons) / len(persons) for g in ("adult", "teen", "child")}
    assert groups["adult"] > 0.7 and groups["teen"] > 0.05 and groups["child"] > 0.03
    assert {p.pose_family for p in persons} == set(POSE_FAMILIES)
    skins = np.array([p.materials["skin"].colour for p in persons])
    assert skins.mean(axis=1).max() > 5 * skins.mean(axis=1).min()  # light to dark
    # Every part a person may wear has its material decided here, not in the renderer.
    for p in persons:
        assert set(p.materials) == {"skin", "lips", "eyes", "brows", "hair", "beard", "top", "bottom", "shoes",
                                    "headwear", "held", "iris", "pupil", "teeth", "tongue", "lashline"}
        assert -35.0 <= p.yaw_deg <= 35.0
        assert p.bottom.legs != "bare" or p.top.kind == "dress"
        assert p.hair.beard_m == 0 or (p.age_group == "adult" and p.phenotype["gender"] > 0.5)
    assert {p.top.kind for p in persons} == set(recipe.garments.tops)
    assert {p.hair.style for p in persons} == set(recipe.hair.styles)
    assert {p.materials["top"].pattern for p in persons} == set(recipe.materials.patterns) - {"denim"}
    assert {p.hair.headwear for p in persons} == set(recipe.hair.headwear_weights)
    shots = [view.shot for scene in scenes[:60] for view in scene.views]
    framings = {name: np.mean([shot.framing == name for shot in shots]) for name in recipe.framings}
    for name, framing in recipe.framings.items():
        assert abs(framings[name] - framing.weight / sum(f.weight for f in recipe.framings.values())) < 0.04, name
    assert all(len(shot.subjects) == 1 for shot in shots if recipe.framings[shot.framing].persons == "one")
    front = np.mean([abs(shot.azimuth_deg) <= 55.0 for shot in shots])
    assert 0.75 <= front <= 0.9  # the front share plus the all-round draws that land in front
    assert {shot.lens for shot in shots} == set(recipe.camera.lenses)
    for scene in scenes[:20]:
        assert len(scene.views) == 20 and all(view.camera is None for view in scene.views)
        for view in scene.views:
            assert len(view.photos) == 3
            assert len({p.light.id for p in view.photos}) == 3
            assert {p.light.id for p in view.photos} <= {light.id for light in lights}
            assert all(p.light.split == "train" for p in view.photos)


def test_poses_stay_within_joint_limits():
    rng = np.random.default_rng(0)
    for family in POSE_FAMILIES:
        for _ in range(50):
            for bone, angles in sample_pose(rng, family).items():
                key = bone if bone in JOINT_LIMITS else bone[:-2] + ".S"
                if key not in JOINT_LIMITS:
                    continue
                for axis, (angle, (lo, hi)) in enumerate(zip(angles, JOINT_LIMITS[key])):
                    if bone.endswith(".R") and axis:
                        lo, hi = -hi, -lo
                    assert lo - 1e-9 <= angle <= hi + 1e-9, (family, bone, axis, angle)


def test_manifest_has_forty_lights_with_a_split_and_checks_files(tmp_path):
    entries = load_manifest()
    assert len(entries) >= 40
    kinds = {e["kind"] for e in entries}
    assert kinds == {"hdri_file", "sky", "overcast", "softbox"}
    assert {e["split"] for e in entries} == {"train", "validation"}
    assert 0.2 < sum(e["split"] == "validation" for e in entries) / len(entries) < 0.35
    hdris = [e for e in entries if e["kind"] == "hdri_file"]
    assert len(hdris) == 24 and all(e["license"] == "CC0-1.0" for e in hdris)
    files = verify_files(entries)  # every file present with its checksum (make fetched the registry ones)
    assert len(files) == 24
    # A user's own HDRI: a good checksum passes, a wrong one is refused naming the file.
    hdri = tmp_path / "mine.exr"
    hdri.write_bytes(b"pretend HDR data")
    import hashlib

    good = {
        "id": "mine",
        "kind": "hdri_file",
        "path": "mine.exr",
        "sha256": hashlib.sha256(b"pretend HDR data").hexdigest(),
        "params": {},
        "source": "me",
        "license": "CC0-1.0",
        "split": "train",
    }
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps({"illuminations": [good]}))
    assert verify_files(load_manifest(manifest), manifest) == {"mine": str(hdri)}
    manifest.write_text(json.dumps({"illuminations": [{**good, "sha256": "0" * 64}]}))
    with pytest.raises(ManifestError, match="mine.exr has sha256"):
        verify_files(load_manifest(manifest), manifest)
    manifest.write_text(json.dumps({"illuminations": [{**good, "kind": "photo"}]}))
    with pytest.raises(ManifestError, match="kind must be"):
        load_manifest(manifest)


def test_bad_recipes_are_refused(tmp_path):
    with pytest.raises(ValueError, match="no such recipe"):
        load_recipe("nonexistent")
    broken = tmp_path / "r.toml"
    broken.write_text('name = "x"\n[persons]\n')
    with pytest.raises(ValueError, match="missing key"):
        load_recipe(broken)
    default = load_recipe("default")
    text = default_path = broken.parent / "edited.toml"
    source = (Path(__file__).resolve().parents[1] / "blender_scenes" / "default.toml").read_text()
    default_path.write_text(source.replace("yaw_deg = [-35.0, 35.0]", "yaw_deg = [35.0, -35.0]"))
    with pytest.raises(ValueError, match="yaw_deg.*low end is above"):
        load_recipe(text)
    default_path.write_text(source.replace("[ground]", "[ground]\nshine = 1.0"))
    with pytest.raises(ValueError, match="unknown key.*shine"):
        load_recipe(text)
    assert recipe_sha256(load_recipe("default")) == recipe_sha256(default)


def test_cameras_look_at_the_persons_with_the_recipes_framing(recipe, lights):
    from types import SimpleNamespace

    from datagen.cameras import bounding_sphere, frame_views, framed_points

    scene = sample_scene(3, 1, recipe, lights)
    rng = np.random.default_rng(0)
    people = []
    for person in scene.persons:
        points = rng.normal(size=(500, 3)) * [0.3, 0.2, 0.5] + [person.position_m[0], person.position_m[1], 0.9]
        people.append(SimpleNamespace(vertices=points, head_top_m=float(points[:, 2].max()) - 0.05))
    framed = frame_views(scene, people, 128)
    for view in framed.views:
        camera, shot = view.camera, view.shot
        region = framed_points(shot, people)
        assert region[:, 2].min() >= shot.cut * min(people[i].head_top_m for i in shot.subjects) - 1e-9
        centre, radius = bounding_sphere(region)
        K, pose = np.array(camera.K), np.array(camera.cam_to_world)
        assert np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(pose[:3, :3]), 1.0)
        assert pose[2, 3] >= shot.min_height_m - 1e-12
        # The jittered look-at point projects to the image centre; the sphere fits the frame.
        target = centre + np.array(shot.look_at_jitter) * radius
        local = pose[:3, :3].T @ (target - pose[:3, 3])
        u, v, w = K @ local
        assert w > 0 and np.allclose([u / w, v / w], [63.5, 63.5], atol=1e-6)
        distance = np.linalg.norm(target - pose[:3, 3])
        assert np.isclose(K[0, 0], shot.focal_mm / shot.sensor_mm * 128)
        if pose[2, 3] > shot.min_height_m:  # not lifted off the ground: the framing is exact
            # The region's sphere spans 1 / margin of the frame (margin < 1 crops into it).
            assert np.isclose(radius / distance, np.sin(np.arctan(shot.sensor_mm / 2 / shot.focal_mm)) / shot.margin)


def test_registry_lights_are_fetched_once_and_checked(tmp_path, monkeypatch):
    import datagen.lights as lights_module

    entry = next(e for e in load_manifest() if e.get("path", "").startswith("cache:"))
    monkeypatch.setattr(lights_module, "CACHE_ROOT", tmp_path)
    assert lights_module.fetch_light_files([entry], echo=lambda line: None) == [entry["id"]]
    path = lights_module.resolve_path(entry)
    assert path.is_relative_to(tmp_path) and verify_files([entry]) == {entry["id"]: str(path)}
    assert lights_module.fetch_light_files([entry], echo=lambda line: None) == []  # already there: nothing fetched
    path.write_bytes(path.read_bytes()[:-10])  # a damaged cache file is refused, then fetched again
    with pytest.raises(ManifestError, match="has sha256"):
        verify_files([entry])
    assert lights_module.fetch_light_files([entry], echo=lambda line: None) == [entry["id"]]
    wrong = {**entry, "sha256": "0" * 64}
    with pytest.raises(ManifestError, match="decodes to sha256"):
        lights_module.fetch_light_files([wrong], echo=lambda line: None)
