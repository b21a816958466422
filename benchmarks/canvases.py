"""Benchmark of the canvases (relief/canvas.py) on rendered photos whose truth is known.

Over a shard folder (default data/v3-256), every ``--every``-th view of the first ``--scenes``
scenes, its first photo and its true instance mask:

- body canvas: the share of persons whose body the pose model finds; the correlation of
  the canvas with the true depth (negated) within each person; for views with two or more
  found persons, the share whose order (nearest first) is right, by the feet (the canvas's
  rule) and by the bodies' scale (pixels per metre) beside it; seconds per photo;
- face canvas: the face detector's boxes on the persons, their median side, and the share
  the face mesh finds.

    python benchmarks/canvases.py [DATA] [--scenes 6] [--every 4]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from relief.canvas import BodyPoser, FaceMesher, body_scale
from relief.persons import PersonSegmenter
from relief.shards import iter_samples, list_shards

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", nargs="?", type=Path, default=ROOT / "data" / "v3-256")
    parser.add_argument("--scenes", type=int, default=6)
    parser.add_argument("--every", type=int, default=4)
    args = parser.parse_args()
    poser, mesher, segmenter = BodyPoser(), FaceMesher(), PersonSegmenter()
    correlations, by_feet, by_scale, seconds = [], [], [], []
    persons = found = boxes = meshed = 0
    sides = []
    for shard in list_shards(args.data)[:args.scenes]:
        for sample in list(iter_samples(shard))[::args.every]:
            instances = sample.mask.astype(np.int64)
            ids = [int(k) for k in np.unique(instances) if k]
            rgb = sample.photos[0]
            started = time.perf_counter()
            canvas = poser.canvas(rgb, instances)
            seconds.append(time.perf_counter() - started)
            finite = np.isfinite(sample.depth)
            scales = {}
            for person in ids:
                persons += 1
                found += canvas.found[person]
                region = (instances == person) & canvas.covered & finite
                if canvas.found[person] and region.sum() > 50:
                    correlations.append(np.corrcoef(canvas.depth[region], -sample.depth[region])[0, 1])
                if canvas.found[person]:
                    points, world = poser.skeleton(rgb, instances == person)
                    scales[person] = body_scale(points, world)
            seen = [k for k in ids if canvas.found[k]]
            if len(seen) >= 2:
                truth = sorted(seen, key=lambda k: np.median(sample.depth[(instances == k) & finite]))
                by_feet.append(truth == [k for k in canvas.order if k in seen])
                by_scale.append(truth == sorted(seen, key=lambda k: -scales[k]))
            mask = instances > 0
            rows, cols = mask.shape
            faces = [b for b in segmenter.faces(rgb.astype(np.float32) / 255.0)
                     if mask[int(np.clip((b[1] + b[3]) / 2, 0, rows - 1)),
                             int(np.clip((b[0] + b[2]) / 2, 0, cols - 1))]]
            boxes += len(faces)
            sides += [max(b[2] - b[0], b[3] - b[1]) for b in faces]
            meshed += sum(mesher.canvas(rgb, faces).found)
    print(f"{args.data}, {args.scenes} scenes, one view in {args.every}: body found for {found} of {persons} "
          f"persons; correlation with the true depth within each person median {np.median(correlations):.2f} "
          f"(quartile {np.percentile(correlations, 25):.2f}, n {len(correlations)}); order right by the feet "
          f"{sum(by_feet)} of {len(by_feet)} views, by the scale {sum(by_scale)}; {np.median(seconds):.3f} s per "
          f"photo (median)")
    if boxes:
        print(f"faces: {boxes} boxes on persons, median side {np.median(sides):.0f} px, the mesh finds {meshed} "
              f"({100 * meshed / boxes:.0f}%)")


if __name__ == "__main__":
    main()
