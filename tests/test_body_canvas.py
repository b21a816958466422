"""The body canvas: the pose model's bones as capsules, on rendered persons whose true depth
is known (a tiny real Blender build), and where nothing is found."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")
pytest.importorskip("mediapipe")
pytestmark = pytest.mark.slow
DATAGEN = str(Path(sys.executable).with_name("datagen"))


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Four scenes of 1-3 persons, four views each, 192x192 (about 30 s)."""
    out = tmp_path_factory.mktemp("bodies")
    subprocess.run([DATAGEN, "build", "--scenes", "4", "--seed", "0", "--out", str(out), "--resolution", "192",
                    "--views", "4", "--photos-per-view", "1", "--samples", "4", "--quiet"],
                   check=True, capture_output=True)
    from relief.shards import iter_dataset

    return list(iter_dataset(out))


@pytest.fixture(scope="module")
def poser():
    from relief.canvas import BodyPoser

    return BodyPoser()


def test_body_canvases_follow_the_true_depth_and_order_the_persons(rendered, poser):
    correlations, orders, found, persons = [], [], 0, 0
    for sample in rendered:
        instances = sample.mask.astype(np.int64)
        ids = [int(k) for k in np.unique(instances) if k]
        canvas = poser.canvas(sample.photos[0], instances)
        for person in ids:
            persons += 1
            found += canvas.found[person]
            region = (instances == person) & canvas.covered & np.isfinite(sample.depth)
            if canvas.found[person] and region.sum() > 50:
                correlations.append(np.corrcoef(canvas.depth[region], -sample.depth[region])[0, 1])
        seen = [k for k in ids if canvas.found[k]]
        if len(seen) >= 2:
            nearest_first = sorted(seen, key=lambda k: np.median(sample.depth[(instances == k)
                                                                               & np.isfinite(sample.depth)]))
            orders.append(nearest_first == [k for k in canvas.order if k in seen])
    assert found >= 0.8 * persons
    # Nearer parts of a body are nearer on its canvas (measured here: median 0.45 over 29 persons).
    assert np.median(correlations) > 0.3, correlations
    # Overlapping or not, the persons come nearest first (measured here: 7 of 8 views).
    assert len(orders) >= 5 and np.mean(orders) >= 0.75, orders


def test_a_smaller_canvas_of_a_large_photo_is_the_full_one_shrunk(rendered, poser):
    """``side``: the canvas worked out on a smaller copy is about the full-size one shrunk
    (depths scaled with the pixels), the same persons found in the same order."""
    from PIL import Image

    from relief.core import shrink_area

    sample = next(s for s in rendered if len(np.unique(s.mask)) > 1)
    photo = np.asarray(Image.fromarray(sample.photos[0]).resize((384, 384), Image.Resampling.BICUBIC))
    instances = np.asarray(Image.fromarray(sample.mask).resize((384, 384), Image.Resampling.NEAREST)).astype(np.int64)
    full, small = poser.canvas(photo, instances), poser.canvas(photo, instances, side=192)
    if small.found != full.found:
        # A person the pose model finds at one size only (its detector is borderline on
        # it): compared on the persons found at both.
        both = [k for k in full.found if full.found[k] and small.found.get(k)]
        instances = np.where(np.isin(instances, both), instances, 0)
        full, small = poser.canvas(photo, instances), poser.canvas(photo, instances, side=192)
    assert small.depth.shape == small.covered.shape == (192, 192) and small.order == full.order
    assert small.found == full.found and any(full.found.values())
    shrunk = shrink_area(full.depth, (192, 192)) / 2
    coverage = shrink_area(full.covered.astype(np.float32), (192, 192))
    inside = small.covered & (coverage > 0.99)
    assert inside.sum() > 100 and (small.covered != (coverage > 0.5)).mean() < 0.02
    # The pose model sees the person at another size, so the bones move by a little.
    assert np.corrcoef(small.depth[inside], shrunk[inside])[0, 1] > 0.9
    assert np.median(np.abs(small.depth[inside] - shrunk[inside])) < 0.1 * np.ptp(shrunk[inside])


def test_a_body_the_pose_model_misses_in_one_framing_is_found_in_the_next(rendered, poser, monkeypatch):
    """The pose model's detector fails now and then on one crop of a person and not on the
    next: with the first framing of every person made to fail, the canvas still finds the
    same bodies, one more pose call each, in about the same places."""
    from types import SimpleNamespace

    # A view of two or more persons, each found at the first try.
    for sample in rendered:
        instances = sample.mask.astype(np.int64)
        plain = poser.canvas(sample.photos[0], instances)
        if len(plain.found) >= 2 and all(plain.found.values()):
            break
    else:
        pytest.fail("no view of two persons whose bodies are all found")
    real, calls = poser._pose, []

    class FirstFramingFails:
        def process(self, image):
            calls.append(image.shape)
            if len(calls) % 2:  # every person's first call: no body
                return SimpleNamespace(pose_landmarks=None, pose_world_landmarks=None)
            return real.process(image)

    monkeypatch.setattr(poser, "_pose", FirstFramingFails())
    retried = poser.canvas(sample.photos[0], instances)
    assert retried.found == plain.found and retried.order == plain.order
    assert len(calls) == 2 * len(plain.found)
    # The bodies stand where they stood; their depths differ (the pose model gives another
    # pose in another framing: correlation 0.4-1.0 between framings on these renders).
    overlap = (plain.covered & retried.covered).sum() / (plain.covered | retried.covered).sum()
    assert overlap > 0.6, overlap


def test_a_region_without_a_body_is_flagged_and_left_empty(poser):
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (160, 160, 3), dtype=np.uint8)
    instances = np.zeros((160, 160), np.int64)
    instances[20:140, 40:120] = 1
    canvas = poser.canvas(noise, instances)
    assert canvas.found == {1: False} and canvas.order == []
    assert not canvas.covered.any() and not canvas.depth.any()


def test_body_depth_is_a_capsule_body_in_front_of_its_hips():
    from relief.canvas import body_depth

    # A standing body facing the camera: image x = 100 + 200 x, y = 100 + 200 y (metres).
    world = np.zeros((33, 3))
    spots = {0: (0, -0.6), 7: (-0.08, -0.62), 8: (0.08, -0.62), 11: (-0.2, -0.45), 12: (0.2, -0.45),
             13: (-0.25, -0.2), 14: (0.25, -0.2), 15: (-0.27, 0.0), 16: (0.27, 0.0), 23: (-0.1, 0.0),
             24: (0.1, 0.0), 25: (-0.1, 0.45), 26: (0.1, 0.45), 27: (-0.1, 0.85), 28: (0.1, 0.85)}
    for index, (x, y) in spots.items():
        world[index, :2] = x, y
    world[15, 2] = -0.3  # the right hand held out towards the camera
    points = 100 + 200 * world[:, :2]
    depth, covered = body_depth(points, world, 200.0, (320, 200))
    hand, chest = depth[100, int(100 + 200 * -0.27)], depth[int(100 + 200 * -0.2), 100]
    assert hand > chest > 0  # the hand held out is nearer than the chest, which is in front of the hips' plane
    assert covered[int(100 + 200 * 0.6), 80] and not covered[10, 10]
