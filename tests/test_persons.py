"""Automatic instance masks through relief-predict: ids, --persons, --mask-only, refusals, quiet.

Real mediapipe and OpenCV models on the example photos (a rendered photo of a group, a
real portrait) and on a group made by pasting the rendered persons side by side.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from relief.labels import regions

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT / "examples" / "photos"
PREDICT = str(Path(sys.executable).with_name("relief-predict"))


def _predict(*args):
    return subprocess.run([PREDICT, *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def group_photo(tmp_path_factory) -> Path:
    """Three persons side by side: the two of a rendered photo and the one of another, pasted
    on the right (their outlines from a first automatic run)."""
    from relief.persons import PersonSegmenter

    folder = tmp_path_factory.mktemp("group")
    two = np.asarray(Image.open(PHOTOS / "synthetic-seed117.png").convert("RGB"))
    one = np.asarray(Image.open(PHOTOS / "synthetic-seed114.png").convert("RGB"))
    person = PersonSegmenter().instances(one.astype(np.float32) / 255) > 0
    rows, cols = np.nonzero(person)
    cut = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    canvas = np.concatenate([two, np.repeat(two[:, -1:], 260, axis=1)], axis=1).copy()
    height = rows.max() + 1 - rows.min()
    top = min(canvas.shape[0] - height, 220)
    patch, keep = one[cut], person[cut]
    region = canvas[top:top + height, 650:650 + patch.shape[1]]
    region[keep] = patch[keep]
    path = folder / "group.png"
    Image.fromarray(canvas).save(path)
    return path


def test_instance_ids_are_consistent(group_photo, tmp_path):
    result = _predict(group_photo, "--out", tmp_path, "--mask-only")
    assert result.returncode == 0, result.stderr
    instances = np.asarray(Image.open(tmp_path / "group.instances.png"))
    mask = np.asarray(Image.open(tmp_path / "group.mask.png")) > 127
    ids = sorted(set(np.unique(instances)) - {0})
    assert ids == list(range(1, len(ids) + 1)) and len(ids) >= 3  # 1..n, nobody merged away
    assert np.array_equal(instances > 0, mask)  # the binary mask is the union of the persons
    centres = [np.nonzero(instances == k)[1].mean() for k in ids]
    assert centres == sorted(centres)  # numbered left to right
    report = json.loads((tmp_path / "group.json").read_text())
    assert report["persons_found"] == len(ids) and report["persons_kept"] == ids
    assert report["export"] is None  # --mask-only: no relief
    assert not list(tmp_path.glob("group.relief.*")) and not list(tmp_path.glob("group.stl"))


def test_persons_keeps_only_the_chosen_ones(group_photo, tmp_path):
    everyone = _predict(group_photo, "--out", tmp_path / "all", "--mask-only")
    assert everyone.returncode == 0, everyone.stderr
    instances = np.asarray(Image.open(tmp_path / "all" / "group.instances.png"))
    result = _predict(group_photo, "--out", tmp_path / "some", "--persons", "1,3", "--formats", "exr")
    assert result.returncode == 0, result.stderr
    kept = np.asarray(Image.open(tmp_path / "some" / "group.instances.png"))
    assert set(np.unique(kept)) == {0, 1, 3}
    assert np.array_equal(kept > 0, np.isin(instances, [1, 3]))
    from relief.exr import read_exr

    channels, _ = read_exr(tmp_path / "some" / "group.relief.exr")
    height = next(iter(channels.values()))
    assert height[instances == 2].max() == 0 and height[instances == 1].max() > 0  # person 2 left out
    missing = _predict(group_photo, "--out", tmp_path / "none", "--persons", "9", "--formats", "exr")
    assert missing.returncode == 1 and "no person 9 (found" in missing.stderr
    bad = _predict(group_photo, "--out", tmp_path / "bad", "--persons", "one")
    assert bad.returncode == 2 and "--persons must be ids" in bad.stderr


def test_a_photo_without_a_person_is_refused_in_one_line(tmp_path):
    empty = tmp_path / "wall.png"
    v, u = np.mgrid[0:300, 0:400]
    Image.fromarray(((np.sin(u / 9.0) * 40 + 120)[..., None] * [1, 0.9, 0.8]).astype(np.uint8)).save(empty)
    result = _predict(empty, "--out", tmp_path / "out", "--mask-only")
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1
    assert lines == [f"error: {empty}: no person found; give a mask as wall.mask.png "
                     "(beside the photo or in --mask-dir)",
                     f"0 of 1 photo(s) done, 1 failed; outputs in {tmp_path / 'out'}"], lines


def test_mask_only_is_quiet_and_its_masks_rerun_as_sidecars(tmp_path):
    photo = PHOTOS / "grace_hopper.jpg"
    result = _predict(photo, "--out", tmp_path / "masks", "--mask-only")
    assert result.returncode == 0
    assert [line for line in result.stderr.splitlines() if line.strip()] == \
        [f"1 of 1 photo(s) done, 0 failed; outputs in {tmp_path / 'masks'}"]  # no TFLite or absl lines
    rerun = _predict(photo, "--out", tmp_path / "relief", "--mask-dir", tmp_path / "masks", "--formats", "exr")
    assert rerun.returncode == 0, rerun.stderr
    report = json.loads((tmp_path / "relief" / "grace_hopper.json").read_text())
    assert report["mask_source"].startswith("sidecar:") and report["persons_found"] >= 1


def test_regions_number_a_binary_mask_left_to_right():
    mask = np.zeros((10, 30), bool)
    mask[2:8, 20:25] = True
    mask[2:8, 3:6] = True
    ids = regions(mask)
    assert ids[5, 4] == 1 and ids[5, 22] == 2 and ids[0, 0] == 0 and ids.dtype == np.uint8


def test_a_dropped_segmenter_and_canvas_makers_close_their_mediapipe_graphs():
    """mediapipe keeps a graph's memory until it is closed (240 MB a segmenter): a process
    that makes segmenters one after another (the tests, a library user's loop) must not keep
    them all."""
    import gc

    from relief.canvas import BodyPoser, FaceMesher
    from relief.detectors import load_mediapipe
    from relief.persons import PersonSegmenter

    # mediapipe's first import in a process keeps its caller's frames (and so the first
    # segmenter) alive for good; import it here first, as any earlier test would have.
    load_mediapipe()
    segmenter, poser, mesher = PersonSegmenter(), BodyPoser(), FaceMesher()
    graphs = [segmenter._detectors._faces, segmenter._detectors._selfie, poser._pose, mesher._mesh]
    assert all(graph._graph is not None for graph in graphs)
    del segmenter, poser, mesher
    gc.collect()
    assert all(graph._graph is None for graph in graphs)
