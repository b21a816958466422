"""A contact sheet of the automatic person masks on photos: each person tinted in its own
colour, one column per method (detection first, the previous iterative pose method, and
with ``--person-net`` the detectors refined by a person network). Prints the persons each
finds and its seconds per photo.

    python benchmarks/mask_sheet.py examples/photos [MORE PHOTOS OR FOLDERS] --out docs/images/masks-examples.png
                                    [--person-net runs/person-net/person-net.safetensors]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from relief.persons import IterativePoseSegmenter, PersonSegmenter  # noqa: E402
from relief.photos import read_photo  # noqa: E402
from relief.sheets import contact_sheet  # noqa: E402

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
    parser.add_argument("--person-net", type=Path, default=None, help="a person network to show as well")
    parser.add_argument("--cell", type=int, default=320, help="the tile's long side, pixels")
    args = parser.parse_args()
    files = []
    for path in args.photos:
        files += sorted(p for p in path.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg")) if path.is_dir() else [path]
    methods = [("detection first", PersonSegmenter()), ("previous: iterative pose", IterativePoseSegmenter())]
    if args.person_net is not None:
        methods.append(("with the person network", PersonSegmenter(network=args.person_net)))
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
