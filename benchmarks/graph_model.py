"""Benchmark of NanoDet's person boxes through relief.graph_model, against its convolutions
as they were.

``relief.graph_model._conv2d`` now keeps each node's kernel as an OIHW tensor in
channels-last order (the activations' own order: NHWC seen as NCHW) and gives torch the
padded activations in that order; the reference reorders the kernel from TensorFlow's HWIO
at every call and passes the padded activations as they come, as before. The person boxes
(``relief.person_detector.PersonDetector.boxes``, down to 0.1) of the example portrait and,
where Debian's opencv-doc is installed, frame 400 of OpenCV's pedestrian video, each at the
768 px working copy the person masks use; one process, median of 7 alternating runs after a
warm-up, the ratio and the largest difference of the boxes (pixels) and scores.

    python benchmarks/graph_model.py
"""

from __future__ import annotations

from pathlib import Path
from unittest import mock

import numpy as np
from alternating import alternating
from PIL import Image

import relief.graph_model as graph_model
from relief.core.resample import detector_copy
from relief.person_detector import PersonDetector

ROOT = Path(__file__).resolve().parents[1]
VIDEO = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


@graph_model._nchw
def reordered_conv2d(node, x, kernel):
    """``_conv2d`` as it was: the kernel reordered at every call."""
    from torch.nn import functional as F

    weight = graph_model._tensor(kernel).permute(3, 2, 0, 1)  # HWIO -> OIHW
    strides, dilations = graph_model._attr(node, "strides")[1:3], graph_model._attr(node, "dilations", [1] * 4)[1:3]
    if graph_model._attr(node, "padding") == "SAME":
        pads = []
        for size, stride, dilation, k in zip(x.shape[2:], strides, dilations, weight.shape[2:]):
            total = max((-(-size // stride) - 1) * stride + (k - 1) * dilation + 1 - size, 0)
            pads = [total // 2, total - total // 2] + pads
        x = F.pad(x, pads)
    return F.conv2d(x, weight, stride=strides, dilation=dilations)


def photos() -> dict[str, np.ndarray]:
    found = {"portrait": np.asarray(Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB"),
                                    np.float32) / 255}
    if VIDEO.exists():
        import cv2

        capture = cv2.VideoCapture(str(VIDEO))
        capture.set(cv2.CAP_PROP_POS_FRAMES, 400)
        ok, frame = capture.read()
        if ok:
            found["video frame 400"] = frame[..., ::-1].astype(np.float32) / 255
    return {name: detector_copy(rgb, 768)[0] for name, rgb in found.items()}


def main() -> None:
    detector = PersonDetector()
    for name, work in photos().items():
        def earlier():
            with mock.patch.dict(graph_model.OPS, {"Conv2D": reordered_conv2d}):
                return detector.boxes(work, min_score=0.1)

        def new():
            return detector.boxes(work, min_score=0.1)

        medians, results = alternating({"earlier": earlier, "new": new}, repeats=7)
        a, b = medians["earlier"], medians["new"]
        reference, result = results["earlier"], results["new"]
        same = len(result) == len(reference)
        box = max((float(np.abs(np.subtract(r[0], n[0])).max()) for r, n in zip(reference, result)), default=0.0)
        score = max((abs(r[1] - n[1]) for r, n in zip(reference, result)), default=0.0)
        print(f"{name}: NanoDet's boxes, kernels reordered per call {a:.3f} s, kept {b:.3f} s, ratio {b / a:.2f}; "
              f"{len(result)} boxes ({'as many' if same else 'NOT as many'} as before), largest difference "
              f"{box:.1e} px, score {score:.1e}", flush=True)


if __name__ == "__main__":
    main()
