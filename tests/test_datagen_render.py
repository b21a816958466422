"""Real Blender renders, tiny: known geometry, mask ids, determinism, resume, verify, skips."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.slow

DATAGEN = str(Path(sys.executable).with_name("datagen"))
TINY = ["--resolution", "48", "--views", "2", "--photos-per-view", "1", "--samples", "4", "--no-progress"]


@pytest.fixture(scope="module")
def renderer():
    from datagen.blender import Renderer
    from datagen.config import RenderSettings

    return Renderer(RenderSettings(resolution=64, samples=4, denoise=False))


def _sphere_person(centre, radius):
    import trimesh

    from datagen.bodies import PersonMesh

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    vertices = (sphere.vertices + centre).astype(np.float32)
    return PersonMesh({"skin": (vertices, sphere.faces.astype(np.int32))}, 0, float(vertices[:, 2].max()))


def _sphere_scene(lights):
    """Two 'persons' (spheres) on the ground under an overcast sky, one view; cameras not yet placed."""
    from datagen.scene import Garment, Ground, Hair, Material, Person, PhotoLight, Scene, Shot, View

    skin = Material((0.5, 0.4, 0.3), 0.5)
    plain = Garment("top", "none", "none", "", *([0.0] * 10), seed=0)
    person = Person(age_group="adult", phenotype={}, pose_family="standing", pose_candidates=(), yaw_deg=0.0,
                    position_m=(0.0, 0.0), footprint_m=0.3, top=plain, bottom=plain,
                    hair=Hair("bald", 1.0, 0.0, 0.0, "none", 0.0, "none", 0), materials={"skin": skin})
    shot = Shot(framing="full_body", subjects=(0, 1), cut=0.0, lens="normal", azimuth_deg=20.0, elevation_deg=15.0,
                focal_mm=50.0, sensor_mm=36.0, margin=1.1, look_at_jitter=(0.0, 0.0, 0.0), roll_deg=3.0,
                min_height_m=0.15, clip_m=(0.05, 500.0))
    photo = PhotoLight(light=lights["overcast-0"], rotation_deg=0.0, strength=1.0, exposure_key=0.18)
    return Scene(seed=0, scene=0, attempt=0, recipe="test", render_seed=5, persons=(person, person),
                 ground=Ground(80.0, Material((0.3, 0.3, 0.3), 0.8)), backdrop=None, views=(View(shot, (photo,)),))


def test_known_geometry_gives_the_expected_depth_and_mask_ids(renderer):
    from datagen.cameras import frame_views
    from datagen.lights import resolve_lights
    from relief.manifest import load_manifest

    lights = {light.id: light for light in resolve_lights(load_manifest(), {})}
    spheres = [(np.array([-0.6, 0.0, 0.5]), 0.5), (np.array([0.7, 0.8, 0.4]), 0.4)]
    people = [_sphere_person(c, r) for c, r in spheres]
    scene = frame_views(_sphere_scene(lights), people, 64)
    (out,) = renderer.render(scene, people)
    camera = scene.views[0].camera
    depth, mask = out["depth"], out["mask"]
    assert set(np.unique(mask)) == {0, 1, 2}
    K, cam_to_world = np.array(camera.K), np.array(camera.cam_to_world)
    v, u = np.mgrid[0:64, 0:64]
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T  # z = 1 in the camera frame
    points = (rays * depth[..., None]).reshape(-1, 3)
    finite = np.isfinite(points).all(axis=1)
    world = np.full_like(points, np.nan)
    world[finite] = points[finite] @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]
    world = world.reshape(64, 64, 3)
    for k, (centre, radius) in enumerate(spheres, start=1):
        # Pixels labelled k lie on sphere k (up to the facets and the pixel footprint).
        distance = np.linalg.norm(world[mask == k] - centre, axis=1)
        assert np.abs(np.median(distance) - radius) < 0.01 * radius
        assert np.percentile(np.abs(distance - radius), 90) < 0.05 * radius
    ground = (mask == 0) & np.isfinite(depth)
    assert np.abs(world[ground][:, 2]).max() < 0.02  # the rest of what is hit is the ground plane
    normals = out["normals"].astype(np.float32)
    assert np.allclose(np.linalg.norm(normals[mask > 0], axis=-1), 1.0, atol=2e-3)
    assert (normals[mask > 0][:, 2] < 0.2).all()  # facing the camera (OpenCV z forward)
    assert out["photos"][0].shape == (64, 64, 3) and out["photos"][0].std() > 5


def _build(out, *extra, check=True):
    return subprocess.run(
        [DATAGEN, "build", "--out", str(out), *TINY, *extra], capture_output=True, text=True, check=check
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    _build(out, "--scenes", "3", "--seed", "11")
    return out


def _shard_bytes(root):
    return {p.name: p.read_bytes() for p in sorted(Path(root).glob("scene-*.tar"))}


def _content(root):
    """Every sample's arrays as bytes and its metadata, less the fields that name the build
    (how many scenes, which worker), which differ by design between the builds compared."""
    from relief.shards import iter_dataset

    content = {}
    for sample in iter_dataset(root):
        meta = json.loads(json.dumps(sample.meta))
        for key in ("scenes", "shard_index", "shard_count"):
            meta["config"].pop(key)
        arrays = [a.tobytes() for a in (*sample.photos, sample.mask, sample.depth, sample.albedo, sample.normals)]
        content[sample.key] = (arrays, meta)
    return content


def test_build_writes_all_passes_and_mask_ids_match_persons(reference):
    from relief.shards import iter_dataset, verify_dataset

    samples = list(iter_dataset(reference))
    assert len(samples) == 6
    assert all(not problems for problems in verify_dataset(reference).values())
    for sample in samples:
        ids = set(np.unique(sample.mask)) - {0}
        assert ids <= set(range(1, len(sample.meta["persons"]) + 1))
        assert [p["mask_id"] for p in sample.meta["persons"]] == list(range(1, len(sample.meta["persons"]) + 1))
        for name in ("depth", "albedo", "normals"):
            assert getattr(sample, name) is not None
        assert np.isfinite(sample.depth[sample.mask > 0]).all()
        assert sample.meta["config"]["seed"] == 11 and sample.meta["versions"]["blender"].startswith("5.0")
    # Every person of a scene shows in at least one of its views.
    for scene in {s.meta["scene"] for s in samples}:
        views = [s for s in samples if s.meta["scene"] == scene]
        seen = set().union(*(set(np.unique(s.mask)) for s in views))
        assert seen - {0} == set(range(1, len(views[0].meta["persons"]) + 1)), scene


def test_same_seed_gives_bit_identical_samples(reference, tmp_path):
    # A build of 2 scenes against one of 3: scenes 0 and 1 do not depend on the count.
    _build(tmp_path, "--scenes", "2", "--seed", "11")
    again, first = _content(tmp_path), _content(reference)
    assert set(again) == {"s000000_v00", "s000000_v01", "s000001_v00", "s000001_v01"}
    for key, value in again.items():
        assert value == first[key], key


def test_a_killed_build_resumes_to_the_uninterrupted_result(reference, tmp_path):
    proc = subprocess.Popen([DATAGEN, "build", "--out", str(tmp_path), *TINY, "--scenes", "3", "--seed", "11"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not (tmp_path / "scene-000000.tar").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)  # into the next scene
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert len(_shard_bytes(tmp_path)) < 3
    result = _build(tmp_path, "--scenes", "3", "--seed", "11")
    assert '"built": ' in result.stderr
    assert _shard_bytes(tmp_path) == _shard_bytes(reference)
    assert not list(tmp_path.glob(".*partial*"))
    # A further rerun does nothing.
    assert '"built": 0' in _build(tmp_path, "--scenes", "3", "--seed", "11").stderr


def test_shard_split_builds_disjoint_parts_of_one_dataset(reference, tmp_path):
    _build(tmp_path, "--scenes", "3", "--seed", "11", "--shard-index", "1", "--shard-count", "2")
    assert set(_shard_bytes(tmp_path)) == {"scene-000001.tar"}
    _build(tmp_path, "--scenes", "3", "--seed", "11", "--shard-index", "0", "--shard-count", "2")
    assert set(_shard_bytes(tmp_path)) == set(_shard_bytes(reference))
    assert _content(tmp_path) == _content(reference)
    other = _build(tmp_path, "--scenes", "3", "--seed", "12", check=False)
    assert other.returncode != 0 and "other options seed" in other.stderr


def test_resuming_with_an_edited_recipe_is_refused_naming_the_change(tmp_path):
    default = (Path(__file__).resolve().parents[1] / "blender_scenes" / "default.toml").read_text()
    recipe = tmp_path / "mine.toml"
    recipe.write_text(default)
    out = tmp_path / "out"
    _build(out, "--scenes", "1", "--views", "1", "--recipe", str(recipe))
    record = json.loads((out / "build.json").read_text())
    assert record["recipe"]["hair"]["beard_probability"] == 0.35 and len(record["recipe_sha256"]) == 64
    recipe.write_text(default.replace("beard_probability = 0.35", "beard_probability = 0.5"))
    refused = _build(out, "--scenes", "2", "--views", "1", "--recipe", str(recipe), check=False)
    assert refused.returncode == 1 and len(refused.stderr.strip().splitlines()) == 1
    assert "hair.beard_probability: 0.35 -> 0.5" in refused.stderr
    assert not (out / "scene-000001.tar").exists()


def test_corrupted_shard_is_reported_by_verify(reference, tmp_path):
    from relief.shards import read_index

    for name, data in _shard_bytes(reference).items():
        (tmp_path / name).write_bytes(data)
        (tmp_path / name.replace(".tar", ".index.json")).write_bytes(
            (reference / name.replace(".tar", ".index.json")).read_bytes()
        )
    shard = tmp_path / "scene-000001.tar"
    member = read_index(shard)["members"][4]
    data = bytearray(shard.read_bytes())
    data[member["offset"] + 7] ^= 0x10
    shard.write_bytes(bytes(data))
    result = subprocess.run([DATAGEN, "verify", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 1
    assert f"member {member['name']} fails its checksum" in result.stdout
    assert "2 of 3 shard(s) sound" in result.stderr


def test_scenes_that_cannot_be_placed_are_skipped_with_a_reason(tmp_path):
    recipe = (Path(__file__).resolve().parents[1] / "blender_scenes" / "default.toml").read_text()
    recipe = recipe.replace("count_weights = { 1 = 0.40, 2 = 0.35, 3 = 0.25 }", "count_weights = { 2 = 1.0 }")
    recipe = recipe.replace("gap_m = [0.05, 0.9]", "gap_m = [-0.6, -0.5]").replace(
        "depth_spread_m = [0.0, 1.2]", "depth_spread_m = [0.0, 0.0]"
    )
    (tmp_path / "crowded.toml").write_text(recipe)
    out = tmp_path / "out"
    result = _build(out, "--scenes", "1", "--recipe", str(tmp_path / "crowded.toml"))
    assert '"skipped": [0]' in result.stderr
    record = json.loads((out / "scene-000000.skipped.json").read_text())
    assert len(record["failures"]) == 3 and all("PlacementError" in f["error"] for f in record["failures"])
    log = [json.loads(line) for line in (out / "build-log.jsonl").read_text().splitlines()]
    assert [e["event"] for e in log].count("attempt_failed") == 3
    assert not list(out.glob("*.tar"))
