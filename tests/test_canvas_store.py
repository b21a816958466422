"""relief-canvas: the canvases of a shard folder's photos beside the shards, resumable,
versioned, checksummed and refused when stale."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import make_sample
from PIL import Image

from relief.canvas_store import CANVAS_VERSION, CanvasError, canvas_paths, canvas_problem, load_canvases
from relief.shards import write_shard

pytest.importorskip("mediapipe")
ROOT = Path(__file__).resolve().parents[1]
CANVAS = str(Path(sys.executable).with_name("relief-canvas"))


@pytest.fixture
def folder(tmp_path):
    """Two shards: the example portrait as a sample's photo (a person everywhere), and one of
    random pixels (no face)."""
    portrait = np.asarray(Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB"))
    sample = make_sample("s000000_v00", 0, size=portrait.shape[:2], photos=1)
    sample.photos = [portrait]
    sample.mask = np.ones(portrait.shape[:2], np.uint8)
    write_shard(tmp_path / "scene-000000.tar", [sample])
    write_shard(tmp_path / "scene-000001.tar", [make_sample("s000001_v00", 1, size=(64, 64), photos=2)])
    return tmp_path


def _run(folder):
    return subprocess.run([CANVAS, str(folder), "--quiet"], capture_output=True, text=True)


def _summary(done) -> dict:
    return json.loads(next(line for line in reversed(done.stderr.splitlines()) if line.startswith("{")))


def test_canvases_are_made_once_and_read_back(folder):
    first = _run(folder)
    assert first.returncode == 0, first.stderr
    assert _summary(first)["made"] == 2
    arrays, record = load_canvases(folder / "scene-000000.tar")
    assert record["version"] == CANVAS_VERSION and record["photos"]["s000000_v00.photo0"]["meshed"] == 1
    depth, covered = arrays["s000000_v00.photo0.face_depth"], arrays["s000000_v00.photo0.face_covered"]
    assert depth.shape == covered.shape == (600, 512) and covered.sum() > 5000 and depth.max() > 20
    assert arrays["s000000_v00.photo0.body_covered"].any() and record["photos"]["s000000_v00.photo0"]["bodies"] == \
        {"1": True}
    noise, record = load_canvases(folder / "scene-000001.tar")
    assert record["photos"]["s000001_v00.photo1"]["meshed"] == 0  # empty and flagged
    assert not noise["s000001_v00.photo1.face_covered"].any()
    # A second run has nothing to do.
    again = _run(folder)
    assert _summary(again) | {"seconds": 0} == \
        {"shards": 2, "made": 0, "already_sound": 2, "failed": 0, "seconds": 0}


def test_stale_corrupt_and_old_canvases_are_refused_and_made_again(folder):
    assert _run(folder).returncode == 0
    shard = folder / "scene-000001.tar"
    arrays, record = canvas_paths(shard)
    # The shard was rebuilt since: its index changed.
    write_shard(shard, [make_sample("s000001_v00", 7, size=(64, 64), photos=2)])
    with pytest.raises(CanvasError, match="stale.*run relief-canvas"):
        load_canvases(shard)
    assert _run(folder).returncode == 0 and canvas_problem(shard) is None
    # A flipped byte in the arrays.
    data = bytearray(arrays.read_bytes())
    data[len(data) // 2] ^= 0xFF
    arrays.write_bytes(bytes(data))
    with pytest.raises(CanvasError, match="does not match its checksum"):
        load_canvases(shard)
    # Canvases of another version.
    assert _run(folder).returncode == 0
    meta = json.loads(record.read_text())
    record.write_text(json.dumps({**meta, "version": CANVAS_VERSION - 1}))
    with pytest.raises(CanvasError, match=f"this photo2relief makes {CANVAS_VERSION}"):
        load_canvases(shard)
    made = _run(folder)
    assert _summary(made)["made"] == 1


def test_a_folder_without_shards_is_one_line(tmp_path):
    done = _run(tmp_path)
    assert done.returncode == 1 and done.stderr.count("\n") == 1 and "no shards found" in done.stderr
