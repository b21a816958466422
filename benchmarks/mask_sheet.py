"""A contact sheet of the automatic person masks on photos: each person tinted in its own
colour, one column per method (detection first and the previous iterative pose method).
Prints the persons each finds and its seconds per photo.

    python benchmarks/mask_sheet.py examples/photos [MORE PHOTOS OR FOLDERS] --out docs/images/masks-examples.png
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photos", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--cell", type=int, default=320, help="the tile's long side, pixels")
    args = parser.parse_args()
    files = []
    for path in args.photos:
        files += (
            sorted(p for p in path.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
            if path.is_dir()
            else [path]
        )
    methods = [("detection first", PersonSegmenter()), ("previous: iterative pose", IterativePoseSegmenter())]
    rows, labels = [], []
    for file in files:
        rgb = read_photo(file).rgb
        tiles, found = [rgb], []
        for name, method in methods:
            started = time.perf_counter()
            ids = method.instances(rgb)
            seconds = time.perf_counter() - started
            tiles.append(overlay(rgb, ids))
            found.append(f"{int(ids.max())}")
            print(f"{file.name}: {name}: {int(ids.max())} persons, {seconds:.2f} s")
        rows.append(tiles)
        labels.append(f"{file.name}: persons found {' / '.join(found)}")
    contact_sheet(rows, labels, args.out, cell=(args.cell, args.cell),
                  columns=["photo"] + [name for name, _ in methods])
    print(args.out)


if __name__ == "__main__":
    main()
