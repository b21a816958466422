"""Benchmark of the person masks on long photos: searched whole against searched in windows.

A panorama of N persons side by side: scikit-image's astronaut N times (N = 2, 3, 4, 6, 8;
512 px tall, N x 512 px wide). Per photo and method: persons found (an id whose outline
matches the astronaut searched alone with IoU >= 0.5 in its tile), faces found, and the
seconds of the mask step (PersonSegmenter.instances). "whole" is the search before the
windows (the photo at 768 px on its long side, however long), "windows" the default
(relief.persons.windows past MAX_ASPECT short sides); the ratio is windows' seconds over
whole's, in the same run.

    python benchmarks/wide_photos.py [--counts 2,3,4,6,8]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def found_persons(ids: np.ndarray, alone: np.ndarray, count: int) -> int:
    width = alone.shape[1]
    found = 0
    for k in range(count):
        tile = ids[:, k * width:(k + 1) * width]
        best = max(((tile == i) & (alone > 0)).sum() / ((tile == i) | (alone > 0)).sum()
                   for i in np.unique(tile)) if tile.any() else 0.0
        found += best >= 0.5
    return int(found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="2,3,4,6,8")
    args = parser.parse_args()
    import skimage.data

    import relief.persons as persons

    one = skimage.data.astronaut().astype(np.float32) / 255
    segmenter = persons.PersonSegmenter()
    alone = segmenter.instances(one)
    windows = persons.windows
    print("| persons | photo | method | persons found | faces found | mask step (s) | ratio |")
    print("|---|---|---|---|---|---|---|")
    for count in (int(c) for c in args.counts.split(",")):
        photo = np.tile(one, (1, count, 1))
        seconds = {}
        for method in ("whole", "windows"):
            persons.windows = windows if method == "windows" else (lambda shape: [(0, 0, shape[1], shape[0])])
            try:
                started = time.perf_counter()
                ids = segmenter.instances(photo)
                seconds[method] = time.perf_counter() - started
                faces = segmenter.faces(photo)
            finally:
                persons.windows = windows
            ratio = f"{seconds['windows'] / seconds['whole']:.2f}" if method == "windows" else ""
            print(f"| {count} | {photo.shape[1]}x{photo.shape[0]} | {method} | {found_persons(ids, alone, count)} "
                  f"of {count} | {len(faces)} | {seconds[method]:.2f} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
