"""Benchmark of a batch of photos with the next photo read ahead (``PhotoRunner.read_ahead``).

relief-predict decodes each photo of a folder while the one before it is worked on (its
masks leave a core idle); before, each photo's decoding came first on the batch's one path.
Here a folder of ``--photos`` JPEGs (the example portrait resized to ``--size``, long side in
pixels, quality 92, each mirrored or not so that no two files are the same) goes through one
runner as relief-predict's loop does, with and without the read-ahead, in turns (``--rounds``,
one warm-up photo first), to relief, STL and preview; the median seconds per photo of each,
the ratio, and whether every relief is identical.

    python benchmarks/read_ahead.py [--photos 3] [--size 4000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps

from relief.export import ExportOptions
from relief.exr import read_exr
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig

ROOT = Path(__file__).resolve().parents[1]


def batch_seconds(runner: PhotoRunner, photos: list[Path], out: Path, ahead: bool) -> float:
    """Seconds per photo of the batch through ``runner``, the next photo read ahead or not."""
    out.mkdir()
    started = time.perf_counter()
    for index, photo in enumerate(photos):
        if ahead and index + 1 < len(photos):
            runner.read_ahead(photos[index + 1])
        runner.run(photo, out)
    return (time.perf_counter() - started) / len(photos)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photos", type=int, default=3)
    parser.add_argument("--size", type=int, default=4000, help="the photos' long side, pixels")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    portrait = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    size = (round(args.size * portrait.width / portrait.height), args.size)
    runner = PhotoRunner(PredictConfig(export=ExportOptions(formats=("exr", "preview", "stl"))))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        photos = []
        for index in range(args.photos):
            image = portrait.resize(size, Image.Resampling.LANCZOS)
            photos.append(tmp / f"photo{index}.jpg")
            (ImageOps.mirror(image) if index % 2 else image).save(photos[-1], quality=92)
        runner.run(photos[0], tmp / "warm-up")
        seconds = {"read in turn": [], "read ahead": []}
        for index in range(args.rounds):
            for name in seconds:
                seconds[name].append(batch_seconds(runner, photos, tmp / f"{name}-{index}", name == "read ahead"))
        same = all(np.array_equal(read_exr(tmp / f"read in turn-0/{p.stem}.relief.exr")[0]["Y"],
                                  read_exr(tmp / f"read ahead-0/{p.stem}.relief.exr")[0]["Y"]) for p in photos)
    runner.close()
    turn, ahead = (float(np.median(seconds[name])) for name in ("read in turn", "read ahead"))
    print(f"{args.photos} photos of {size[0]}x{size[1]} (JPEG), {args.rounds} rounds: read in turn {turn:.2f} s "
          f"a photo, read ahead {ahead:.2f} s a photo, ratio {ahead / turn:.3f}; reliefs identical: {same}")


if __name__ == "__main__":
    main()
