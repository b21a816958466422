"""Benchmark of the person-mask step against an earlier method, in one process.

``PersonSegmenter.instances`` (the new method) and one of ``benchmarks/masks.py``'s earlier
methods (``--against``, default ``all-tiles``) alternating on four photos: the example
portrait at 1024 px, frames 400 and 700 of OpenCV's pedestrian video (where Debian's
opencv-doc is installed; 3 and 7 persons found) and scikit-image's rocket (no people).
Median of 5 after two warm-ups each, the ratio new / earlier.

    python benchmarks/mask_time.py [--against all-tiles|hog-1.05|weak-search-vouchers|any-outline-fills|
                                              guide-per-pass|grid-first|all-pairs|repeated-boxes|hog-always]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from PIL import Image

from relief.persons import PersonSegmenter

from masks import (
    AllPairsSegmenter,
    AllTilesSegmenter,
    AnyOutlineFillsSegmenter,
    FineHogDetectors,
    GridFirstSegmenter,
    GuidePerPassSegmenter,
    HogAlwaysDetectors,
    RepeatedBoxesSegmenter,
    WeakSearchVouchersSegmenter,
)

ROOT = Path(__file__).resolve().parents[1]
VIDEO = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")
AGAINST = {"all-tiles": AllTilesSegmenter, "hog-1.05": lambda: PersonSegmenter(detectors=FineHogDetectors()),
           "weak-search-vouchers": WeakSearchVouchersSegmenter, "any-outline-fills": AnyOutlineFillsSegmenter,
           "guide-per-pass": GuidePerPassSegmenter, "grid-first": GridFirstSegmenter,
           "all-pairs": AllPairsSegmenter, "repeated-boxes": RepeatedBoxesSegmenter,
           "hog-always": lambda: PersonSegmenter(detectors=HogAlwaysDetectors())}


def photos() -> dict[str, np.ndarray]:
    import skimage.data

    portrait = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    found = {"portrait at 1024 px": np.asarray(portrait.resize((873, 1024), Image.Resampling.LANCZOS),
                                               np.float32) / 255}
    if VIDEO.exists():
        import cv2

        capture = cv2.VideoCapture(str(VIDEO))
        for number in (400, 700):
            capture.set(cv2.CAP_PROP_POS_FRAMES, number)
            ok, frame = capture.read()
            if ok:
                found[f"video frame {number}"] = frame[..., ::-1].astype(np.float32) / 255
    found["rocket (no people)"] = skimage.data.rocket().astype(np.float32) / 255
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", choices=sorted(AGAINST), default="all-tiles")
    args = parser.parse_args()
    new, earlier = PersonSegmenter(), AGAINST[args.against]()
    for name, rgb in photos().items():
        for _ in range(2):
            new.instances(rgb)
            earlier.instances(rgb)
        times = {"new": [], "earlier": []}
        for _ in range(5):
            for key, method in (("new", new), ("earlier", earlier)):
                started = time.perf_counter()
                method.instances(rgb)
                times[key].append(time.perf_counter() - started)
        a, b = np.median(times["earlier"]), np.median(times["new"])
        print(f"{name}: mask step {args.against} {a:.3f} s, new {b:.3f} s, ratio {b / a:.2f}", flush=True)


if __name__ == "__main__":
    main()
