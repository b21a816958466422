"""The TensorFlow.js graph executor (against torch's own ops) and NanoDet's person boxes on
real and rendered photos (the shipped model files)."""

import base64
import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image
from torch.nn import functional as F

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT / "examples" / "photos"


def _attr_s(text):
    return {"s": base64.b64encode(text.encode()).decode()}


def _graph(tmp_path, kernel, bias, *, stride, padding, extra_op=None):
    """A model.json + weights: input -> Conv2D -> Add(bias) -> LeakyRelu (-> extra_op)."""
    nodes = [
        {"name": "x", "op": "Placeholder", "attr": {"dtype": {"type": "DT_FLOAT"}}},
        {"name": "kernel", "op": "Const"}, {"name": "bias", "op": "Const"},
        {"name": "conv", "op": "Conv2D", "input": ["x", "kernel"],
         "attr": {"padding": _attr_s(padding), "data_format": _attr_s("NHWC"),
                  "strides": {"list": {"i": ["1", str(stride), str(stride), "1"]}},
                  "dilations": {"list": {"i": ["1", "1", "1", "1"]}}}},
        {"name": "add", "op": "Add", "input": ["conv", "bias"]},
        {"name": "out", "op": "LeakyRelu", "input": ["add"], "attr": {"alpha": {"f": 0.1}}},
    ]
    if extra_op:
        nodes.append({"name": "odd", "op": extra_op, "input": ["out"]})
    weights = [{"name": "kernel", "shape": list(kernel.shape), "dtype": "float32",
                "quantization": {"dtype": "float16", "original_dtype": "float32"}},
               {"name": "bias", "shape": list(bias.shape), "dtype": "float32"}]
    (tmp_path / "w.bin").write_bytes(kernel.astype(np.float16).tobytes() + bias.astype(np.float32).tobytes())
    path = tmp_path / "model.json"
    path.write_text(json.dumps({"format": "graph-model", "modelTopology": {"node": nodes},
                                "weightsManifest": [{"paths": ["w.bin"], "weights": weights}]}))
    return path


@pytest.mark.parametrize("stride,padding", [(1, "SAME"), (2, "SAME"), (2, "VALID")])
def test_a_graph_models_convolution_matches_torch(tmp_path, stride, padding):
    from relief.graph_model import GraphModel

    rng = np.random.default_rng(0)
    kernel = rng.normal(size=(3, 3, 2, 4)).astype(np.float32)  # HWIO, as TensorFlow stores it
    bias = rng.normal(size=4).astype(np.float32)
    x = torch.from_numpy(rng.normal(size=(1, 9, 10, 2)).astype(np.float32))  # NHWC, odd sizes
    out = GraphModel(_graph(tmp_path, kernel, bias, stride=stride, padding=padding)).run({"x": x}, ["out"])[0]
    weight = torch.from_numpy(kernel.astype(np.float16).astype(np.float32)).permute(3, 2, 0, 1)
    nchw = x.permute(0, 3, 1, 2)
    if padding == "SAME":  # TensorFlow's: the odd pixel after, and the output ceil(size / stride)
        pad_h = max((-(-9 // stride) - 1) * stride + 3 - 9, 0)
        pad_w = max((-(-10 // stride) - 1) * stride + 3 - 10, 0)
        nchw = F.pad(nchw, [pad_w // 2, pad_w - pad_w // 2, pad_h // 2, pad_h - pad_h // 2])
    expected = F.leaky_relu(F.conv2d(nchw, weight, torch.from_numpy(bias), stride=stride), 0.1).permute(0, 2, 3, 1)
    if padding == "SAME":
        assert out.shape[1:3] == (-(-9 // stride), -(-10 // stride))
    assert torch.allclose(out, expected, atol=1e-5)


def test_a_graph_model_with_an_unknown_op_or_truncated_weights_is_refused(tmp_path):
    from relief.graph_model import GraphModel, GraphModelError

    kernel, bias = np.ones((1, 1, 2, 4), np.float32), np.zeros(4, np.float32)
    with pytest.raises(GraphModelError, match="ops TopKV2 are not supported"):
        GraphModel(_graph(tmp_path, kernel, bias, stride=1, padding="SAME", extra_op="TopKV2"))
    path = _graph(tmp_path, kernel, bias, stride=1, padding="SAME")
    (tmp_path / "w.bin").write_bytes((tmp_path / "w.bin").read_bytes()[:-4])
    with pytest.raises(GraphModelError, match="truncated"):
        GraphModel(path)


def test_the_shipped_person_detector_files_are_the_recorded_ones():
    record = (ROOT / "relief" / "models" / "THIRD_PARTY.md").read_text()
    for name in ("nanodet.json", "nanodet.bin"):
        digest = hashlib.sha256((ROOT / "relief" / "models" / "person-detector" / name).read_bytes()).hexdigest()
        assert re.search(rf"`{re.escape(name)}`\s+(SHA-256\s+)?`{digest}`", record), name


@pytest.fixture(scope="module")
def detector():
    from relief.person_detector import PersonDetector

    return PersonDetector()


def test_nanodet_boxes_the_portrait_and_each_rendered_person(detector):
    portrait = np.asarray(Image.open(PHOTOS / "grace_hopper.jpg").convert("RGB"))
    boxes = detector.boxes(portrait)
    (x0, y0, x1, y1), score = boxes[0]
    rows, cols = portrait.shape[:2]
    assert score > 0.6 and (x1 - x0) > 0.6 * cols and (y1 - y0) > 0.6 * rows  # her, filling the frame
    assert detector.boxes(portrait.astype(np.float32) / 255)[0][1] == pytest.approx(score, abs=1e-4)
    # Two rendered persons side by side: one box each, around each one's body.
    photo = np.asarray(Image.open(PHOTOS / "synthetic-seed117.png").convert("RGB"))
    sure = [box for box, score in detector.boxes(photo) if score > 0.5]
    assert len(sure) == 2
    left, right = sorted(sure, key=lambda box: box[0])
    assert left[2] < right[0] + 0.1 * photo.shape[1]  # side by side, not one box over both
    for box in sure:
        assert (box[3] - box[1]) > 0.4 * photo.shape[0]


def test_a_cell_where_another_class_rivals_the_person_gives_no_person_box(detector, monkeypatch):
    import skimage.data

    import relief.person_detector as person_detector

    # scikit-image's cat: NanoDet's person probability reaches 0.59 over it, with a dog at
    # 0.31 in the same cell; without the rule that box became a person of its own.
    cat = skimage.data.chelsea()
    portrait = np.asarray(Image.open(PHOTOS / "grace_hopper.jpg").convert("RGB"))
    assert not [box for box, score in detector.boxes(cat, min_score=0.1) if score >= person_detector.PERSON_SCORE]
    with_rule = detector.boxes(portrait)
    monkeypatch.setattr(person_detector, "RIVAL_SHARE", np.inf)
    assert max(score for _, score in detector.boxes(cat)) > 0.5
    # The portrait's person has no rival: her box is the same with the rule and without.
    assert detector.boxes(portrait)[0] == with_rule[0]
