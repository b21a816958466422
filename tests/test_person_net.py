"""The person network: its targets, its grouping, real training steps that resume exactly,
the shipped model, and its model files."""

import json

import numpy as np
import pytest
import torch

from relief import person_net
from relief.person_net import OFFSET_UNIT, PersonNet, group, person_edges
from train.person_net import PersonNetConfig, targets, train


def _two_persons(side: int = 256) -> np.ndarray:
    ids = np.zeros((side, side), np.uint8)
    ids[40:220, 30:100] = 1
    ids[60:240, 90:170] = 2  # in front of person 1, overlapping its right edge
    ids[100:160, 200:230] = 3
    return ids


def test_person_edges_mark_only_where_two_persons_touch():
    ids = _two_persons()
    edges = person_edges(ids)
    assert edges[100, 89] == 1 and edges[100, 90] == 1  # 1 meets 2
    assert edges[100, 29] == 0 and edges[100, 30] == 0  # 1 meets the background
    assert edges[130, 199:231].sum() == 0  # person 3 touches nobody


def test_targets_point_at_each_persons_centre():
    ids = _two_persons()
    person, heat, offset = targets(ids)
    assert np.array_equal(person > 0, ids > 0)
    for k in (1, 2, 3):
        rows, cols = np.nonzero(ids == k)
        pointed_x = cols + offset[0][ids == k] * OFFSET_UNIT
        pointed_y = rows + offset[1][ids == k] * OFFSET_UNIT
        assert np.allclose(pointed_x, cols.mean(), atol=1e-3) and np.allclose(pointed_y, rows.mean(), atol=1e-3)
        assert heat[int(round(rows.mean())), int(round(cols.mean()))] > 0.98
    assert heat[ids == 0].min() < 1e-3


def test_grouping_recovers_the_persons_from_perfect_maps():
    ids = _two_persons()
    person, heat, offset = targets(ids)
    logit = lambda p: torch.logit(torch.from_numpy(p).clamp(1e-4, 1 - 1e-4))  # noqa: E731
    output = torch.cat([logit(person)[None], logit(heat)[None], torch.from_numpy(offset)])
    grouped = group(output)
    assert np.array_equal(grouped > 0, ids > 0)
    for k in (1, 2, 3):  # one predicted id per true person, each whole
        assert len(np.unique(grouped[ids == k])) == 1
    assert len(np.unique(grouped)) == 4


def _tiny_data(folder, count=6):
    rng = np.random.default_rng(0)
    ids = np.stack([np.roll(_two_persons(), 10 * i, axis=1) for i in range(count)])
    rgb = (rng.random((count, 256, 256, 3)) * 60).astype(np.uint8)
    rgb[ids > 0] += 150
    prior = np.where(ids > 0, 230, 10).astype(np.uint8)
    for name in ("scene-000000", "scene-000001"):
        np.savez_compressed(folder / f"{name}.npz", rgb=rgb, truth=ids, prior=prior, prior_ids=ids)
    (folder / "config.json").write_text(json.dumps({"data": "tiny"}))


@pytest.mark.slow
def test_training_steps_learn_and_resume_exactly(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    _tiny_data(data)
    common = dict(data=str(data), batch=2, checkpoint_every=50, val_every=2, threads=1)
    whole = train(PersonNetConfig(out=str(tmp_path / "whole"), steps=100, **common))
    assert train(PersonNetConfig(out=str(tmp_path / "halves"), steps=100, **common), stop_at=50) is None
    halves = train(PersonNetConfig(out=str(tmp_path / "halves"), steps=100, **common))
    a, info = person_net.load(whole)
    b, _ = person_net.load(halves)
    for (name, x), y in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.allclose(x.float(), y.float(), atol=1e-6), name
    log = [json.loads(line) for line in (tmp_path / "whole" / "train-log.jsonl").read_text().splitlines()]
    assert log[-1]["person"] < log[0]["person"]  # it learns
    assert info["format"] == person_net.FORMAT_NAME and info["validation"]["total"] > 0


@pytest.mark.slow
def test_segmenter_runs_a_trained_network(tmp_path):
    """PersonSegmenter(network=...) loads a model file and returns ids 1..n at the photo's size."""
    from pathlib import Path

    from PIL import Image

    from relief.persons import PersonSegmenter

    data = tmp_path / "data"
    data.mkdir()
    _tiny_data(data)
    model = train(PersonNetConfig(data=str(data), out=str(tmp_path / "run"), steps=50, batch=2, val_every=2, threads=1))
    photo = Path(__file__).resolve().parents[1] / "examples" / "photos" / "synthetic-seed117.png"
    rgb = np.asarray(Image.open(photo).convert("RGB"), np.float32) / 255
    ids = PersonSegmenter(network=model).instances(rgb)
    assert ids.shape == rgb.shape[:2] and ids.dtype == np.uint8
    assert sorted(set(np.unique(ids)) - {0}) == list(range(1, int(ids.max()) + 1))


def test_bad_model_files_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="person-net.safetensors: person network file missing"):
        person_net.load(tmp_path / "person-net.safetensors")
    net = PersonNet((8, 8, 8, 8, 8))
    person_net.save(tmp_path / "person-net", net, {})
    description = tmp_path / "person-net.json"
    description.write_text(json.dumps({**json.loads(description.read_text()), "format": "other"}))
    with pytest.raises(ValueError, match="person-net.json: not a photo2relief-person-net"):
        person_net.load(tmp_path / "person-net.safetensors")


def test_training_leaves_torchs_thread_count_as_it_was(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    _tiny_data(data, count=2)
    before = torch.get_num_threads()
    train(PersonNetConfig(data=str(data), out=str(tmp_path / "run"), steps=1, batch=1, val_every=2,
                          threads=1 if before != 1 else 2))
    assert torch.get_num_threads() == before
