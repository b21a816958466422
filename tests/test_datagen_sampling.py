"""Scene sampling, recipes and the light manifest: deterministic, pure Python, checked."""

import json

import numpy as np
import pytest

from datagen.config import BuildConfig
from datagen.lights import ManifestError, load_manifest, verify_files
from datagen.poses import JOINT_LIMITS, POSE_FAMILIES, sample_pose
from datagen.recipe import load_recipe
from datagen.sampling import sample_scene


@pytest.fixture(scope="module")
def recipe():
    return load_recipe("default")


@pytest.fixture(scope="module")
def lights():
    return [e for e in load_manifest() if e["split"] == "train"]


def test_scene_depends_on_seed_and_index_only(recipe, lights):
    a = sample_scene(7, 3, recipe, lights)
    b = sample_scene(7, 3, recipe, lights)
    assert a == b
    assert json.loads(json.dumps(a)) == a  # plain JSON types
    assert sample_scene(7, 4, recipe, lights) != a
    assert sample_scene(8, 3, recipe, lights) != a
    assert sample_scene(7, 3, recipe, lights, attempt=1) != a
    # How many scenes a build holds does not enter: a shard split sees the same scene 3.
    shard = BuildConfig(scenes=10, seed=7, shard_index=1, shard_count=2)
    assert 3 in shard.my_scenes() and sample_scene(shard.seed, 3, recipe, lights) == a


def test_recipe_distributions(recipe, lights):
    scenes = [sample_scene(0, k, recipe, lights) for k in range(300)]
    counts = np.bincount([len(s["persons"]) for s in scenes], minlength=4)[1:] / 300
    np.testing.assert_allclose(counts, [0.40, 0.35, 0.25], atol=0.08)
    persons = [p for s in scenes for p in s["persons"]]
    groups = {g: sum(p["age_group"] == g for p in persons) / len(persons) for g in ("adult", "teen", "child")}
    assert groups["adult"] > 0.7 and groups["teen"] > 0.05 and groups["child"] > 0.03
    assert {p["pose_family"] for p in persons} == set(POSE_FAMILIES)
    skins = np.array([p["appearance"]["skin"] for p in persons])
    assert skins.mean(axis=1).max() > 5 * skins.mean(axis=1).min()  # light to dark
    for scene in scenes[:20]:
        assert len(scene["views"]) == 20
        for view in scene["views"]:
            assert len(view["photos"]) == 3
            assert len({p["illumination"] for p in view["photos"]}) == 3
            assert {p["illumination"] for p in view["photos"]} <= {e["id"] for e in lights}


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


def test_manifest_has_the_papers_twenty_lights_and_checks_files(tmp_path):
    entries = load_manifest()
    assert len(entries) >= 20
    kinds = {e["kind"] for e in entries}
    assert kinds == {"hdri_file", "sky", "overcast"}
    assert {e["split"] for e in entries} == {"train", "validation"}
    assert sum(e["kind"] == "hdri_file" for e in entries) == 8
    files = verify_files(entries)
    assert len(files) == 8
    # A user's own HDRI: a good checksum passes, a wrong one is refused naming the file.
    hdri = tmp_path / "mine.exr"
    hdri.write_bytes(b"pretend HDR data")
    import hashlib
    good = {"id": "mine", "kind": "hdri_file", "path": "mine.exr", "sha256": hashlib.sha256(b"pretend HDR data").hexdigest(),
            "params": {}, "source": "me", "license": "CC0-1.0", "split": "train"}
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
