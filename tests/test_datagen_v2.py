"""datagen v2 with real (tiny) renders: framings keep their promise, garments and hair are
geometry in the depth pass, and dressing is deterministic."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.slow

RECIPE = Path(__file__).resolve().parents[1] / "blender_scenes" / "default.toml"
FRAMINGS = ("full_body", "knees_up", "waist_up", "head_shoulders")


@pytest.fixture(scope="module")
def lights(verified_lights):
    return verified_lights


def _recipe(tmp_path, framing: str):
    """The default recipe with one person and only ``framing``."""
    from datagen.recipe import load_recipe

    text = RECIPE.read_text().replace("count_weights = { 1 = 0.40, 2 = 0.35, 3 = 0.25 }", "count_weights = { 1 = 1.0 }")
    for name in FRAMINGS:
        text = re.sub(rf"^{name} = {{ weight = [0-9.]+", f"{name} = {{ weight = {1.0 if name == framing else 0.0}",
                      text, flags=re.M)
    path = tmp_path / f"{framing}.toml"
    path.write_text(text)
    return load_recipe(path)


def _factory(bodies, lights, recipe, resolution=64):
    from datagen.config import BuildConfig, RenderSettings
    from datagen.factory import SceneFactory

    config = BuildConfig(scenes=1, render=RenderSettings(resolution=resolution, samples=1, denoise=False))
    return SceneFactory(config, recipe, lights, bodies=bodies)


def test_framings_give_the_person_pixel_shares_they_promise(bodies, lights, tmp_path):
    shares = {}
    for framing in FRAMINGS:
        factory = _factory(bodies, lights, _recipe(tmp_path, framing))
        samples = [s for scene in (0, 1) for s in factory.samples(scene, views=4, photos_per_view=1)]
        assert {s.meta["camera"]["framing"] for s in samples} == {framing}
        masks = [s.mask for s in samples]
        shares[framing] = float(np.mean([(m > 0).mean() for m in masks]))
    # Closer framings fill more of the photo; head and shoulders at least a quarter of it,
    # full-body views (where the ground and sky show) under a fifth.
    ordered = [shares[f] for f in FRAMINGS]
    assert ordered == sorted(ordered), shares
    assert shares["head_shoulders"] > 0.25 and shares["full_body"] < 0.2, shares
    assert shares["head_shoulders"] > 2.5 * shares["full_body"], shares


def test_garments_and_hair_are_geometry_in_the_depth_pass(bodies, lights, tmp_path):
    from datagen.bodies import PersonMesh

    factory = _factory(bodies, lights, _recipe(tmp_path, "waist_up"), resolution=96)
    description, (person,) = factory.describe(4, views=2, photos_per_view=1)
    spec = description.persons[0]
    naked = PersonMesh({"skin": person.parts["skin"]}, person.pose_index, person.head_top_m)
    dressed_views = list(factory.renderer.render(description, [person]))
    naked_views = list(factory.renderer.render(description, [naked]))
    worn = [name for name in person.parts if name not in ("skin", "eyes", "lips")]
    assert {"top", "shoes"} <= set(worn) and (spec.hair.style == "bald" or "hair" in worn)
    for dressed, bare in zip(dressed_views, naked_views):
        both = (dressed["mask"] > 0) & (bare["mask"] > 0)
        nearer = bare["depth"][both] - dressed["depth"][both]
        # Clothes and hair stand in front of the skin (by their base offset and more), and
        # nowhere behind it; their folds make the difference vary.
        assert np.mean(nearer > 0.003) > 0.4 and np.percentile(nearer, 1) > -0.002
        assert nearer.std() > 0.002
        # So the training target differs where a garment is.
        from relief.core import height_target

        focal = description.views[0].camera.K[0][0]
        assert (
            np.abs(height_target(dressed["depth"], both, focal) - height_target(bare["depth"], both, focal)).max()
            > 0.05
        )


def test_dressing_is_deterministic_and_follows_the_description(bodies, lights, tmp_path):
    from datagen.sampling import sample_scene

    recipe = _recipe(tmp_path, "full_body")
    spec = sample_scene(2, 7, recipe, lights).persons[0]
    first, again = bodies.person(spec), bodies.person(spec)
    assert first.parts.keys() == again.parts.keys()
    for name in first.parts:
        for a, b in zip(first.parts[name], again.parts[name]):
            np.testing.assert_array_equal(a, b)
    # Another fold seed moves the folds, not the body.
    other = bodies.person(dataclasses.replace(spec, top=dataclasses.replace(spec.top, seed=spec.top.seed + 1)))
    np.testing.assert_array_equal(other.parts["skin"][0], first.parts["skin"][0])
    assert np.abs(other.parts["top"][0] - first.parts["top"][0]).max() > 1e-4
    # Looser garments stand further out.
    loose = bodies.person(dataclasses.replace(spec, top=dataclasses.replace(spec.top, ease_m=spec.top.ease_m + 0.02)))
    assert np.median(np.linalg.norm(loose.parts["top"][0] - first.parts["top"][0], axis=1)) > 0.015
