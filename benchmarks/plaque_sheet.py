"""A sheet of the plaque options in 3D: the example portrait's relief made into every shape,
with a frame, hangers (seen from the back) and bends, each mesh as relief-predict writes it.

Each view is the STL drawn by a small z-buffer of surface samples (trimesh's even sampling,
lit per facet from the upper left and from the front), from the front and below at 35
degrees, or from behind for the hangers.

    python benchmarks/plaque_sheet.py [--out docs/images/plaque-options.png]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from relief.export import ExportOptions, export_relief
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig
from relief.sheets import contact_sheet

ROOT = Path(__file__).resolve().parents[1]
PORTRAIT = ROOT / "examples" / "photos" / "grace_hopper.jpg"
VIEW = 360  # pixels, the long side of each view
SAMPLES = 900_000
OPTIONS = [
    ("rectangle (default)", {}, "front"),
    ("--shape rounded", dict(shape="rounded", corner_mm=15.0), "front"),
    ("--shape oval", dict(shape="oval"), "front"),
    ("--shape circle --frame-mm 6", dict(shape="circle", frame_mm=6.0), "front"),
    ("--frame-mm 8 --frame-height-mm 3", dict(frame_mm=8.0, frame_height_mm=3.0), "front"),
    ("--hang keyhole --base-mm 6 (back)", dict(hang="keyhole", base_mm=6.0), "back"),
    ("--shape rounded --hang holes (back)", dict(shape="rounded", hang="holes"), "back"),
    ("--bend-mm 60 (convex)", dict(bend_mm=60.0), "top"),
    ("--bend-mm -70 (concave)", dict(bend_mm=-70.0), "top"),
    ("oval, frame 6, keyhole, bend 90", dict(shape="oval", frame_mm=6.0, hang="keyhole", base_mm=6.0, bend_mm=90.0),
     "front"),
]


def view(mesh: trimesh.Trimesh, side: str, seed: int = 0) -> np.ndarray:
    """``mesh`` drawn from ``front`` (below the picture at 35 degrees), ``back`` (behind it,
    turned about the vertical) or ``top`` (from above the picture's top edge, to show a
    bend); grey ``(H, W)`` in [0, 1]."""
    points, faces = trimesh.sample.sample_surface_even(mesh, SAMPLES, seed=seed)
    normals = mesh.face_normals[faces]
    centre = mesh.bounds.mean(axis=0)
    p, n = points - centre, normals.copy()
    if side == "back":  # turned half about the picture's vertical
        p[:, [0, 2]] *= -1
        n[:, [0, 2]] *= -1
    tilt = np.radians({"front": 35.0, "back": 15.0, "top": 60.0}[side])
    rotation = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    # Seen along -z after tipping the picture's top away: x right, y up on the screen.
    p, n = p @ rotation.T, n @ rotation.T
    # Only surfaces facing the viewer: a gap between samples then shows as a gap (filled
    # below), not as the far side of the solid seen through it.
    facing = n[:, 2] > 0
    p, n = p[facing], n[facing]
    light = np.array([-0.5, 0.6, 0.62])
    light /= np.linalg.norm(light)
    brightness = 0.15 + 0.7 * np.clip(n @ light, 0, None) + 0.15 * np.clip(n[:, 2], 0, None)
    scale = (VIEW - 8) / max(np.ptp(p[:, 0]), np.ptp(p[:, 1]))
    cols = np.rint((p[:, 0] - p[:, 0].min()) * scale).astype(int) + 4
    rows = np.rint((p[:, 1].max() - p[:, 1]) * scale).astype(int) + 4
    height, width = rows.max() + 5, cols.max() + 5
    depth = np.full((height, width), -np.inf)
    np.maximum.at(depth, (rows, cols), p[:, 2])
    image = np.full((height, width), np.nan)
    front = p[:, 2] >= depth[rows, cols]
    image[rows[front], cols[front]] = brightness[front]
    # Pixels no sample reached inside the body take their neighbours' mean (no salt).
    depth[np.isinf(depth)] = np.nan
    for _ in range(2):
        gaps = np.isnan(image)
        shade_around, depth_around = _neighbours(image), _neighbours(depth)
        fill = gaps & (np.sum(~np.isnan(shade_around), axis=0) >= 5)
        image[fill] = np.nanmean(shade_around[:, fill], axis=0)
        depth[fill] = np.nanmax(depth_around[:, fill], axis=0)
    # Dark lines where the depth jumps by more than 1 mm (the edges of pockets, frames and walls).
    body = ~np.isnan(depth)
    level = np.where(body, depth, -1e9)
    jump = np.zeros_like(body)
    jump[:, 1:] |= np.abs(np.diff(level, axis=1)) > 1.0
    jump[1:, :] |= np.abs(np.diff(level, axis=0)) > 1.0
    image = np.where(body, image, 0.08)
    image[jump & body] *= 0.35
    return image


def _neighbours(values: np.ndarray) -> np.ndarray:
    """The 8 neighbours of every pixel, ``(8, H, W)``, NaN outside."""
    height, width = values.shape
    padded = np.pad(values, 1, constant_values=np.nan)
    return np.stack([padded[1 + dr:1 + dr + height, 1 + dc:1 + dc + width]
                     for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "plaque-options.png")
    args = parser.parse_args()
    runner = PhotoRunner(PredictConfig(export=ExportOptions(formats=("stl",))))
    tiles, labels = [], []
    with tempfile.TemporaryDirectory() as tmp:
        _, relief = runner.relief(PORTRAIT, Path(tmp))
        for index, (label, changes, side) in enumerate(OPTIONS):
            options = ExportOptions(formats=("stl",), long_side_mm=120.0, **changes)
            report = export_relief(relief, Path(tmp) / str(index), "plaque", options)
            mesh = trimesh.load(report.files["stl"], force="mesh")
            tiles.append(view(mesh, side))
            labels.append(f"{label}: {report.width_mm:.0f}x{report.height_mm:.0f}x{report.thickness_mm:.1f} mm, "
                          f"{report.triangles} triangles, watertight {mesh.is_watertight}")
            # The mesh step: the relief solid, then the plaque's booleans and bend.
            print(f"{labels[-1]}; mesh {report.seconds['mesh']:.2f} s")
    rows = [tiles[i:i + 2] for i in range(0, len(tiles), 2)]
    row_labels = [" | ".join(labels[i:i + 2]) for i in range(0, len(labels), 2)]
    print(contact_sheet(rows, row_labels, args.out, cell=(VIEW + 40, VIEW + 10)))


if __name__ == "__main__":
    main()
