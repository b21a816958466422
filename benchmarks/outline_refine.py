"""Benchmark of the outline refinement (relief.core.outline.refine_instances) alone, against
an earlier form of it (``--against``):

- ``guide-per-pass``: computing the photo's window statistics at every pass. The person-mask
  step's last part moves the detectors' soft outline onto the photo's edges by three
  guided-filter passes (``snap_mask``). The guide's window means and the inverses of its
  3x3 covariances do not depend on the mask, so they are now computed once
  (``GuidedFilter``); the reference recomputes them at every pass, as before.
- ``exact-nearest``: each refined pixel's id from scipy's exact distance transform with
  indices, as before OpenCV's (``relief.core.outline._nearest_ids``).

On the example portrait and frame 400 of OpenCV's pedestrian video (where Debian's
opencv-doc is installed), at 1024 px, the detectors' ids and probability computed once;
median of 9 alternating runs after a warm-up, in one process, the ratio and the number of
pixels whose id differs.

    python benchmarks/outline_refine.py [--against guide-per-pass|exact-nearest]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from alternating import alternating
from PIL import Image

import relief.core.outline as outline
from relief.persons import PersonSegmenter

from masks import GuidePerPassSegmenter

ROOT = Path(__file__).resolve().parents[1]
VIDEO = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


def photos() -> dict[str, np.ndarray]:
    found = {"portrait": Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")}
    if VIDEO.exists():
        import cv2

        video = cv2.VideoCapture(str(VIDEO))
        video.set(cv2.CAP_PROP_POS_FRAMES, 400)
        ok, frame = video.read()
        if ok:
            found["video frame 400"] = Image.fromarray(frame[..., ::-1])
    out = {}
    for name, image in found.items():
        scale = 1024 / max(image.size)
        image = image.resize((round(image.size[0] * scale), round(image.size[1] * scale)), Image.Resampling.LANCZOS)
        out[name] = np.asarray(image, np.float32) / 255
    return out


def exact_nearest_ids(labels: np.ndarray, reach: float) -> np.ndarray:
    """``relief.core.outline._nearest_ids`` as it was: scipy's exact transform with indices."""
    from scipy.ndimage import distance_transform_edt

    distance, (rows, cols) = distance_transform_edt(labels == 0, return_indices=True)
    return np.where(distance <= reach, labels[rows, cols], 0).astype(np.uint8)


EARLIER = {"guide-per-pass": ("snap_mask", GuidePerPassSegmenter.snap_mask, "guide per pass", "kept"),
           "exact-nearest": ("_nearest_ids", exact_nearest_ids, "scipy's nearest", "OpenCV's")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", choices=sorted(EARLIER), default="guide-per-pass")
    args = parser.parse_args()
    attribute, replacement, earlier_name, new_name = EARLIER[args.against]
    segmenter = PersonSegmenter()
    for name, rgb in photos().items():
        labels, probability = segmenter.detect(rgb)
        new = lambda: outline.refine_instances(rgb, labels, probability)  # noqa: E731

        def earlier():
            original = getattr(outline, attribute)
            setattr(outline, attribute, replacement)
            try:
                return outline.refine_instances(rgb, labels, probability)
            finally:
                setattr(outline, attribute, original)

        medians, results = alternating({"earlier": earlier, "new": new}, repeats=9)
        a, b = medians["earlier"], medians["new"]
        reference, result = results["earlier"], results["new"]
        print(f"{name}: refinement, {earlier_name} {a:.3f} s, {new_name} {b:.3f} s, ratio {b / a:.2f}; "
              f"ids differing on {int((result != reference).sum())} pixels", flush=True)


if __name__ == "__main__":
    main()
