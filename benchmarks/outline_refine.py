"""Benchmark of the outline refinement (relief.core.outline.refine_instances) alone, against
an earlier form of it (``--against``):

- ``guide-per-pass``: computing the photo's window statistics at every pass. The person-mask
  step's last part moves the detectors' soft outline onto the photo's edges by three
  guided-filter passes (``snap_mask``). The guide's window means and the inverses of its
  3x3 covariances do not depend on the mask, so they are now computed once
  (``GuidedFilter``); the reference recomputes them at every pass, as before.
- ``exact-nearest``: each refined pixel's id from scipy's exact distance transform with
  indices, as before OpenCV's (``relief.core.outline._nearest_ids``).
- ``interleaved-guide``: the guided filter with its channels interleaved in ``(h, w, C)``
  arrays and each window's pixel count box-filtered at every mean, as before
  ``GuidedFilter`` kept them as planes (stop 43).

On the example portrait and frame 400 of OpenCV's pedestrian video (where Debian's
opencv-doc is installed), at 1024 px, the detectors' ids and probability computed once;
median of 9 alternating runs after a warm-up, in one process, the ratio and the number of
pixels whose id differs.

    python benchmarks/outline_refine.py [--against guide-per-pass|exact-nearest|interleaved-guide]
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


class InterleavedGuidedFilter:
    """``relief.core.outline.GuidedFilter`` as it was: the guide's channels, the window
    means and the coefficients interleaved in ``(h, w, C)`` arrays, each window's pixel
    count box-filtered at every mean."""

    _PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))

    def __init__(self, guide: np.ndarray, radius: int, eps: float = 1e-3, *, subsample: int = 1):
        import cv2

        self.full = np.asarray(guide, np.float32)
        rows, cols = self.full.shape[:2]
        self.subsample = subsample
        small = self.full
        if subsample > 1:
            self.small_size = (max(1, cols // subsample), max(1, rows // subsample))
            small = cv2.resize(self.full, self.small_size, interpolation=cv2.INTER_AREA)
            radius = max(1, round(radius / subsample))
        self.guide, self.radius = small, radius
        products = np.stack([small[..., i] * small[..., j] for i, j in self._PAIRS], axis=-1)
        means = outline.box_mean(np.concatenate([small, products], axis=-1), radius)
        self.mean_i = means[..., 0:3]
        c = {pair: means[..., 3 + n] - self.mean_i[..., pair[0]] * self.mean_i[..., pair[1]]
             for n, pair in enumerate(self._PAIRS)}
        for i in range(3):
            c[i, i] = c[i, i] + eps
        # The inverse of each window's regularised 3x3 covariance, in closed form.
        adjugate = {(0, 0): c[1, 1] * c[2, 2] - c[1, 2] ** 2, (0, 1): c[0, 2] * c[1, 2] - c[0, 1] * c[2, 2],
                    (0, 2): c[0, 1] * c[1, 2] - c[0, 2] * c[1, 1], (1, 1): c[0, 0] * c[2, 2] - c[0, 2] ** 2,
                    (1, 2): c[0, 1] * c[0, 2] - c[0, 0] * c[1, 2], (2, 2): c[0, 0] * c[1, 1] - c[0, 1] ** 2}
        determinant = c[0, 0] * adjugate[0, 0] + c[0, 1] * adjugate[0, 1] + c[0, 2] * adjugate[0, 2]
        self.inverse = {pair: value / determinant for pair, value in adjugate.items()}

    def __call__(self, source: np.ndarray) -> np.ndarray:
        """``(H, W)`` source -> ``(H, W)`` float32 refined, as :func:`guided_filter`."""
        import cv2

        source = np.asarray(source, np.float32)
        rows, cols = source.shape
        if self.subsample > 1:
            source = cv2.resize(source, self.small_size, interpolation=cv2.INTER_AREA)
        stacked = np.concatenate([source[..., None], self.guide * source[..., None]], axis=-1)
        means = outline.box_mean(stacked, self.radius)
        mean_p, mean_ip = means[..., 0], means[..., 1:4]
        cov_ip = mean_ip - self.mean_i * mean_p[..., None]
        a = np.stack([sum(self.inverse[min(i, j), max(i, j)] * cov_ip[..., j] for j in range(3)) for i in range(3)],
                     axis=-1)
        b = mean_p - np.einsum("hwi,hwi->hw", a, self.mean_i)
        coefficients = outline.box_mean(np.concatenate([a, b[..., None]], axis=-1), self.radius)
        mean_a, mean_b = coefficients[..., :3], coefficients[..., 3]
        if self.subsample > 1:
            mean_a = cv2.resize(np.ascontiguousarray(mean_a), (cols, rows), interpolation=cv2.INTER_LINEAR)
            mean_b = cv2.resize(np.ascontiguousarray(mean_b), (cols, rows), interpolation=cv2.INTER_LINEAR)
        return (np.einsum("hwi,hwi->hw", mean_a, self.full) + mean_b).astype(np.float32)



EARLIER = {"guide-per-pass": ("snap_mask", GuidePerPassSegmenter.snap_mask, "guide per pass", "kept"),
           "exact-nearest": ("_nearest_ids", exact_nearest_ids, "scipy's nearest", "OpenCV's"),
           "interleaved-guide": ("GuidedFilter", InterleavedGuidedFilter, "interleaved", "planes")}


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
