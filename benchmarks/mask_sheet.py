"""A contact sheet of the automatic person masks on photos: each person tinted in its own
colour, one column per method: detection first (the shipped one), the same without
NanoDet's person boxes (HOG's only, as before it), the same with several persons per pose
call (``several_poses.py``) and the first, iterative pose method.
Prints the persons each finds and its seconds per photo.

    python benchmarks/mask_sheet.py examples/photos [MORE PHOTOS OR FOLDERS] --out docs/images/masks-examples.png

Besides files and folders: ``astronaut`` (scikit-image's photo) and ``VIDEO.avi@FRAME`` (a
frame of a video, e.g. OpenCV's pedestrian video
``/usr/share/doc/opencv-doc/examples/data/vtest.avi@400``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from several_poses import SeveralPosesDetectors

from relief.detectors import Detectors
from relief.persons import PersonSegmenter
from relief.photos import read_photo
from relief.sheets import contact_sheet

from old_masks import IterativePoseSegmenter

COLOURS = np.array([(230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
                    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (170, 110, 40)])


def overlay(rgb: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """``rgb (H, W, 3)`` float in [0, 1], ``ids (H, W)`` -> uint8 with each person tinted and
    the background darkened."""
    out = rgb * 0.45
    for k in range(1, int(ids.max()) + 1):
        inside = ids == k
        out[inside] = 0.45 * rgb[inside] + 0.55 * COLOURS[(k - 1) % len(COLOURS)] / 255
    return np.clip(np.rint(out * 255), 0, 255).astype(np.uint8)


def load(source: str) -> tuple[str, np.ndarray]:
    """A photo's name and ``(H, W, 3)`` float RGB from a file, ``astronaut`` or ``VIDEO@FRAME``."""
    if source == "astronaut":
        import skimage.data

        return source, skimage.data.astronaut().astype(np.float32) / 255
    if "@" in source:
        import cv2

        path, frame = source.rsplit("@", 1)
        video = cv2.VideoCapture(path)
        video.set(cv2.CAP_PROP_POS_FRAMES, int(frame))
        ok, image = video.read()
        if not ok:
            raise SystemExit(f"{path}: no frame {frame}")
        return f"{Path(path).name} frame {frame}", cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(np.float32) / 255
    return Path(source).name, read_photo(Path(source)).rgb


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photos", nargs="+")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--cell", type=int, default=320, help="the tile's long side, pixels")
    args = parser.parse_args()
    sources = []
    for source in args.photos:
        path = Path(source)
        sources += (
            sorted(str(p) for p in path.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            if path.is_dir()
            else [source]
        )
    methods = [("detection first", PersonSegmenter()),
               ("without NanoDet", PersonSegmenter(detectors=Detectors(bodies=("hog",)))),
               ("several persons per pose call", PersonSegmenter(detectors=SeveralPosesDetectors())),
               ("first: iterative pose", IterativePoseSegmenter())]
    rows, labels = [], []
    for source in sources:
        name, rgb = load(source)
        tiles, found = [rgb], []
        for method_name, method in methods:
            started = time.perf_counter()
            ids = method.instances(rgb)
            seconds = time.perf_counter() - started
            tiles.append(overlay(rgb, ids))
            found.append(f"{int(ids.max())}")
            print(f"{name}: {method_name}: {int(ids.max())} persons, {seconds:.2f} s")
        rows.append(tiles)
        labels.append(f"{name}: persons found {' / '.join(found)}")
    contact_sheet(rows, labels, args.out, cell=(args.cell, args.cell),
                  columns=["photo"] + [name for name, _ in methods])
    print(args.out)


if __name__ == "__main__":
    main()
