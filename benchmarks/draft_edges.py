"""Benchmark of the drafted edges (relief.core.compose.draft_edges) at export, against the
way it was.

The draft limits each height to a cone rising from the outline and rounds the meeting with
a smooth minimum. It worked on every pixel of the photo; it now works on the band where the
cone comes within 12 rounding scales of the relief (elsewhere nothing changes), and gives
the same heights to the last bit. Reliefs: ``relief-predict``'s (the shipped model, every
default) of the example portrait and of synthetic-seed117 (three persons), at 1024 px and
at 12 MP (their aspect kept), scaled to millimetres as the export does (the default 150 mm long
side and 4 mm depth); the reference is the code before, copied here. Median of 5
alternating runs after a warm-up, the ratio, and whether the two results are identical.

    python benchmarks/draft_edges.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from alternating import alternating
from PIL import Image

from relief.core.compose import DRAFT_UNDER_CONE, _distance_inside, _lowered_under, draft_edges
from relief.core.relief import scale_relief
from relief.export import ExportOptions
from relief.mesh import solid_size
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig

ROOT = Path(__file__).resolve().parents[1]


def draft_edges_everywhere(height_mm, mask, *, pixel_mm, angle_deg, round_mm=0.25, under_cone=DRAFT_UNDER_CONE):
    """``draft_edges`` as it was: the smooth minimum's terms on every pixel."""
    height_mm = np.asarray(height_mm, np.float64)
    mask = np.asarray(mask, bool)
    distance_mm = (_distance_inside(mask) - 0.5) * pixel_mm
    cone = np.maximum(distance_mm, 0.0) * np.tan(np.radians(angle_deg))
    lowered = _lowered_under(height_mm, mask, cone, under_cone) if under_cone > 0 else height_mm
    k = max(round_mm, 1e-9)
    soft = np.minimum(lowered, cone)
    apart = np.abs(lowered - cone) / k
    near = mask & (apart < 12.0)
    soft[near] -= k * np.log1p(np.exp(-apart[near]))
    return np.minimum(np.maximum(np.where(mask, soft, 0.0), 0.0), lowered)


def main() -> None:
    options = ExportOptions()
    runner = PhotoRunner(PredictConfig(export=ExportOptions(formats=("png",))))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in ("grace_hopper.jpg", "synthetic-seed117.png"):
            image = Image.open(ROOT / "examples" / "photos" / name).convert("RGB")
            for label in ("1024 px", "12 MP"):
                width, height = image.size
                scale = 1024 / max(width, height) if label == "1024 px" else np.sqrt(12e6 / (width * height))
                size = (round(width * scale), round(height * scale))
                path = tmp / f"{Path(name).stem}-{label.replace(' ', '')}.png"
                image.resize(size, Image.Resampling.LANCZOS).save(path)
                _, relief = runner.relief(path, tmp)
                solid = solid_size(relief.shape, long_side_mm=options.long_side_mm - 2 * options.frame_mm,
                                   relief_depth_mm=options.relief_depth_mm, base_mm=options.base_mm)
                heights = scale_relief(relief, options.relief_depth_mm)
                pixel_mm = solid.width_mm / (relief.shape[1] - 1)
                mask = relief > 0
                args = dict(pixel_mm=pixel_mm, angle_deg=options.edge_angle_deg)
                medians, results = alternating({"everywhere": lambda: draft_edges_everywhere(heights, mask, **args),
                                                "band": lambda: draft_edges(heights, mask, **args)}, repeats=5)
                a, b = medians["everywhere"], medians["band"]
                same = np.array_equal(results["everywhere"], results["band"])
                print(f"{name} at {label} ({size[0]}x{size[1]}): every pixel {a:.3f} s, the band {b:.3f} s, "
                      f"ratio {b / a:.2f}; identical: {same}", flush=True)


if __name__ == "__main__":
    main()
