"""A TensorFlow.js graph model run with torch: the few ops a convolutional detector needs.

TensorFlow.js graph models (``model.json``: a TensorFlow GraphDef as JSON, plus binary
weight files, maybe stored as float16) are how several permissively licensed detectors
trained on real photos reach the npm registry. TensorFlow itself is a 500 MB install that
clashes with mediapipe's protobuf; the graphs of plain detectors are small (a few hundred
nodes of convolutions, pads, activations, resizes and reshapes), so this module evaluates
them node by node: float tensors in torch (NHWC as TensorFlow keeps them), integer
constants in numpy. An op it does not know is refused by name when the model loads.

    model = GraphModel("nanodet.json")
    scores, boxes = model.run({"input_1": x}, ["Identity", "Identity_3"])
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

STORED = {"float32": np.float32, "int32": np.int32, "bool": np.bool_, "float16": np.float16,
          "uint8": np.uint8, "uint16": np.uint16}


class GraphModelError(ValueError):
    """A model file this module cannot run (unreadable, truncated, or an unknown op)."""


class GraphModel:
    """A loaded graph model; :meth:`run` evaluates the nodes an output needs, once each."""

    def __init__(self, model_json: str | Path):
        path = Path(model_json)
        try:
            meta = json.loads(path.read_text())
            nodes = meta["modelTopology"]["node"]
            self.constants = _weights(path, meta["weightsManifest"])
        except (OSError, ValueError, KeyError) as error:
            raise GraphModelError(f"{path}: not a readable TensorFlow.js graph model ({error})") from None
        self.nodes = {node["name"]: node for node in nodes}
        self.signature = meta.get("signature", {})
        unknown = sorted({node["op"] for node in nodes} - set(OPS) - {"Const", "Placeholder"})
        if unknown:
            raise GraphModelError(f"{path}: ops {', '.join(unknown)} are not supported by relief.graph_model")

    def run(self, feeds: dict, outputs: list[str]) -> list:
        """The ``outputs`` (node names, ``name:k`` for a node's k-th output) with the
        placeholders given in ``feeds`` (torch tensors, NHWC or as the graph expects)."""
        values = dict(feeds)
        order = self._order(outputs)
        for name in order:
            node = self.nodes[name]
            if name in values:
                continue
            if node["op"] == "Const":
                values[name] = self.constants[name]
                continue
            if node["op"] == "Placeholder":
                raise GraphModelError(f"placeholder {name!r} needs a value in feeds")
            inputs = [_lookup(values, ref) for ref in node.get("input", []) if not ref.startswith("^")]
            values[name] = OPS[node["op"]](node, *inputs)
        return [_lookup(values, ref) for ref in outputs]

    def _order(self, outputs: list[str]) -> list[str]:
        """The nodes the outputs depend on, each after its inputs (no recursion: graphs are deep)."""
        order, state = [], {}
        stack = [(ref.partition(":")[0], False) for ref in outputs]
        while stack:
            name, expanded = stack.pop()
            if expanded:
                state[name] = "done"
                order.append(name)
                continue
            if state.get(name):
                continue
            state[name] = "open"
            stack.append((name, True))
            for ref in self.nodes[name].get("input", []):
                parent = ref.lstrip("^").partition(":")[0]
                if not state.get(parent):
                    stack.append((parent, False))
        return order


def _lookup(values: dict, ref: str):
    name, _, index = ref.partition(":")
    value = values[name]
    return value[int(index or 0)] if isinstance(value, tuple) else value


def _weights(path: Path, manifest: list[dict]) -> dict[str, np.ndarray]:
    """Every constant of the weight files, float16-stored or affine-quantised ones as float32."""
    constants = {}
    for group in manifest:
        data = b"".join((path.parent / name).read_bytes() for name in group["paths"])
        offset = 0
        for weight in group["weights"]:
            count = int(np.prod(weight["shape"], dtype=np.int64))
            quantised = weight.get("quantization")
            stored = np.dtype(STORED[quantised["dtype"] if quantised else weight["dtype"]])
            if offset + count * stored.itemsize > len(data):
                raise ValueError(f"the weight files end inside {weight['name']!r} (truncated)")
            raw = np.frombuffer(data, stored, count, offset)
            offset += count * stored.itemsize
            if quantised and quantised["dtype"] != "float16":
                raw = raw * np.float32(quantised["scale"]) + np.float32(quantised["min"])
            constants[weight["name"]] = raw.astype(STORED[weight["dtype"]]).reshape(weight["shape"])
    return constants


def _attr(node: dict, key: str, default=None):
    value = node.get("attr", {}).get(key)
    if value is None:
        return default
    if "s" in value:
        return base64.b64decode(value["s"]).decode()
    if "list" in value:
        return [int(v) for v in value["list"].get("i", [])]
    for kind, cast in (("i", int), ("f", float), ("b", bool), ("type", str)):
        if kind in value:
            return cast(value[kind])
    return default


def _tensor(value):
    import torch

    return value if torch.is_tensor(value) else torch.from_numpy(np.ascontiguousarray(value))


def _array(value) -> np.ndarray:
    return value.numpy() if hasattr(value, "numpy") else np.asarray(value)


def _binary(function):
    """An elementwise op: in torch when either side is a tensor, else on the numpy constants."""
    def op(node, a, b):
        import torch

        if torch.is_tensor(a) or torch.is_tensor(b):
            return function(_tensor(a), _tensor(b))
        return function(a, b)
    return op


def _nchw(function):
    """An NHWC op done by torch's NCHW one."""
    def op(node, x, *rest):
        return function(node, _tensor(x).permute(0, 3, 1, 2), *rest).permute(0, 2, 3, 1)
    return op


@_nchw
def _conv2d(node, x, kernel):
    import torch
    from torch.nn import functional as F

    if _attr(node, "data_format", "NHWC") != "NHWC":
        raise GraphModelError(f"{node['name']}: only NHWC convolutions are supported")
    # The kernel HWIO -> OIHW, in channels-last order as the activations are (NHWC seen as
    # NCHW): made once per node and kept on it (a node belongs to one model), not at every
    # call (NanoDet's boxes 0.67-0.95x the time of reordering both at each call:
    # benchmarks/graph_model.py).
    weight = node.get("_weight")
    if weight is None:
        weight = _tensor(kernel).permute(3, 2, 0, 1).contiguous(memory_format=torch.channels_last)
        node["_weight"] = weight
    strides, dilations = _attr(node, "strides")[1:3], _attr(node, "dilations", [1, 1, 1, 1])[1:3]
    if _attr(node, "padding") == "SAME":  # TensorFlow's SAME: the extra pixel after
        pads = []
        for size, stride, dilation, k in zip(x.shape[2:], strides, dilations, weight.shape[2:]):
            total = max((-(-size // stride) - 1) * stride + (k - 1) * dilation + 1 - size, 0)
            pads = [total // 2, total - total // 2] + pads
        x = F.pad(x, pads)
    return F.conv2d(x.contiguous(memory_format=torch.channels_last), weight, stride=strides, dilation=dilations)


@_nchw
def _max_pool(node, x):
    from torch.nn import functional as F

    if _attr(node, "padding") != "VALID":
        raise GraphModelError(f"{node['name']}: only VALID max pooling is supported")
    return F.max_pool2d(x, _attr(node, "ksize")[1:3], _attr(node, "strides")[1:3])


@_nchw
def _resize_bilinear(node, x, size):
    from torch.nn import functional as F

    if _attr(node, "align_corners", False) or not _attr(node, "half_pixel_centers", False):
        raise GraphModelError(f"{node['name']}: only half-pixel-centre bilinear resizing is supported")
    return F.interpolate(x, size=[int(v) for v in _array(size)], mode="bilinear", align_corners=False)


def _pad(node, x, paddings, constant=0.0):
    from torch.nn import functional as F

    pads = [int(v) for pair in _array(paddings)[::-1] for v in pair]  # last axis first
    return F.pad(_tensor(x), pads, value=float(_array(constant)))


def _concat(node, *parts):
    import torch

    axis, parts = int(_array(parts[-1])), parts[:-1]
    if any(torch.is_tensor(p) for p in parts):
        return torch.cat([_tensor(p) for p in parts], dim=axis)
    return np.concatenate(parts, axis=axis)


def _reshape(node, x, shape):
    shape = [int(v) for v in _array(shape)]
    return x.reshape(shape)


def _split_v(node, x, sizes, axis):
    import torch

    return tuple(torch.split(_tensor(x), [int(v) for v in _array(sizes)], dim=int(_array(axis))))


def _sparse_to_dense(node, indices, shape, values, default):
    shape = _array(shape).astype(np.int64)
    dense = np.full(shape, _array(default), dtype=_array(values).dtype)
    dense[tuple(_array(indices).reshape(-1, len(shape)).T)] = _array(values)
    return dense


def _leaky_relu(node, x):
    from torch.nn import functional as F

    return F.leaky_relu(_tensor(x), _attr(node, "alpha", 0.2))


def _sigmoid(node, x):
    return _tensor(x).sigmoid()


OPS = {
    "Identity": lambda node, x: x,
    "Add": _binary(lambda a, b: a + b), "AddV2": _binary(lambda a, b: a + b), "Pad": _pad, "PadV2": _pad,
    "Transpose": lambda node, x, perm: _tensor(x).permute(*[int(v) for v in _array(perm)]),
    "Conv2D": _conv2d, "MaxPool": _max_pool, "ResizeBilinear": _resize_bilinear, "LeakyRelu": _leaky_relu,
    "Sigmoid": _sigmoid, "ConcatV2": _concat, "Reshape": _reshape, "SplitV": _split_v,
    "SparseToDense": _sparse_to_dense,
}
