"""Benchmark of composing a large photo's relief at DNet's working size (``relief.pipeline``):
a 12 MP photo's relief is worked out at 4 MP (``relief.predict.MAX_DETAIL_PIXELS``) and was
enlarged to the photo's size before the composition (frame sinking, heads, face depth,
levelling); it is now composed at 4 MP and enlarged after it
(:func:`relief.core.enlarge_relief`). The reference is the code before (``predict_relief``
with ``full_size=True``), in the same process.

Photos: the example portrait, scikit-image's astronaut and synthetic-seed117 (three persons),
enlarged to 12 MP (their aspect kept); ``relief-predict``'s defaults. Per photo: the seconds
of the fusion and the composition (median of 3 alternating runs after a warm-up), the ratio,
and the difference of the two reliefs in millimetres (scaled to the default 4 mm depth as
the export does): the largest, the 99.9th percentile and the rms over the persons. With
``--sheet PATH`` both reliefs, lit from the left (the default preview's light), side by side.

    python benchmarks/compose_size.py [--sheet /tmp/compose-size.png]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

import relief.pipeline as pipeline
from relief.core import scale_relief, shade
from relief.export import ExportOptions
from relief.predict import PredictConfig
from relief.sheets import contact_sheet

ROOT = Path(__file__).resolve().parents[1]


def photos(tmp: Path) -> dict[str, Path]:
    import skimage.data

    images = {"portrait": Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB"),
              "astronaut": Image.fromarray(skimage.data.astronaut()),
              "synthetic-seed117": Image.open(ROOT / "examples" / "photos" / "synthetic-seed117.png").convert("RGB")}
    paths = {}
    for name, image in images.items():
        scale = np.sqrt(12e6 / (image.size[0] * image.size[1]))
        paths[name] = tmp / f"{name}-12mp.png"
        image.resize((round(image.size[0] * scale), round(image.size[1] * scale)), Image.Resampling.LANCZOS).save(
            paths[name])
    return paths


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sheet", type=Path)
    args = parser.parse_args()
    runner = pipeline.PhotoRunner(PredictConfig(export=ExportOptions(formats=("png",))))
    predict = pipeline.predict_relief
    depth = ExportOptions().relief_depth_mm
    tiles, labels = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, path in photos(tmp).items():
            times, reliefs = {"composed at 12 MP": [], "composed at 4 MP": []}, {}
            for run in range(4):
                for key in times:
                    full = key == "composed at 12 MP"
                    pipeline.predict_relief = lambda *a, full=full, **k: predict(*a, **{**k, "full_size": full})
                    try:
                        started = time.perf_counter()
                        result, relief = runner.relief(path, tmp)
                        elapsed = time.perf_counter() - started
                    finally:
                        pipeline.predict_relief = predict
                    if run:
                        times[key].append(result.seconds["fusion"] + result.seconds["composition"])
                    reliefs[key] = scale_relief(relief, depth)
            before, after = (float(np.median(times[key])) for key in times)
            old, new = reliefs.values()
            persons = (old > 0) | (new > 0)
            difference = np.abs(new - old)[persons]
            print(f"{name} at {old.shape[1]}x{old.shape[0]}: fusion and composition, at 12 MP {before:.2f} s, "
                  f"at 4 MP {after:.2f} s, ratio {after / before:.2f} (the whole photo {elapsed:.2f} s); "
                  f"difference of the reliefs: largest {difference.max():.3f} mm, 99.9th percentile "
                  f"{np.percentile(difference, 99.9):.3f} mm, rms {np.sqrt(np.mean(difference ** 2)):.4f} mm "
                  f"(depth {depth} mm)", flush=True)
            if args.sheet:  # each relief lit from the left, and a 600 px crop of it at full size
                row = []
                for heights in (old, new):
                    lit = np.clip(shade(heights, pixel_size=150.0 / max(heights.shape), azimuth_deg=180.0,
                                        elevation_deg=20.0), 0, 1)
                    image = Image.fromarray((lit * 255).astype(np.uint8))
                    row.append(np.asarray(image.resize((round(600 * heights.shape[1] / heights.shape[0]), 600),
                                                       Image.Resampling.BOX)))
                    r, c = np.argwhere(persons).mean(axis=0).astype(int)
                    row.append((lit[max(r - 300, 0):r + 300, max(c - 300, 0):c + 300] * 255).astype(np.uint8))
                tiles.append(row)
                labels.append(f"{name}: composed at 12 MP (whole, crop), composed at 4 MP (whole, crop)")
    if args.sheet:
        contact_sheet(tiles, labels, args.sheet)
        print(f"sheet: {args.sheet}")


if __name__ == "__main__":
    main()
