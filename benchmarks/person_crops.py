"""Persons' own structure passes (relief.person_crops) against one pass, on rendered strips.

A wide group or a street shows each person small: held-out rendered views (exact depth) are
set side by side in strips of ``--tiles``, each view shrunk to ``--tile-scale`` of its size,
with their instance ids and canvases, and each strip goes through
:func:`relief.predict.predict_relief` as relief-predict runs it: one pass (no instances),
and with the persons' own passes at each zoom cap of ``--zooms``. Every view of a strip is
scored against its own reference (relief-eval's metrics, ``relief.evaluate``), beside the
same view predicted alone (relief-eval's figure at that size). Prints a table and the
seconds per strip.

    python benchmarks/person_crops.py data/v3-heldout --tiles 4 --tile-scale 1 --zooms 1,2
    python benchmarks/person_crops.py data/v3-heldout --tiles 4 --tile-scale 0.5 --zooms 1,2

The data must have relief-canvas's files when the model takes canvases.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import relief.person_crops as person_crops
from relief.canvas_store import ShardCanvases
from relief.core import shrink_area
from relief.evaluate import metrics, reference_relief
from relief.networks import needs_canvas
from relief.predict import canvas_at, load_networks, predict_relief
from relief.shards import iter_samples

SCORED = ("angular_error_deg", "within_10deg", "shaded_ssim", "bandpass_corr")


def views(data: Path, scale: float, alpha: float, canvases: ShardCanvases | None, limit: int):
    """``(rgb, ids, canvas, reference)`` per held-out view at ``scale`` of its size, one photo per view."""
    count = 0
    for shard in sorted(data.glob("scene-*.tar")):
        for index, sample in enumerate(iter_samples(shard)):
            if sample.depth is None or (sample.mask > 0).sum() < 50:
                continue
            chosen = index % len(sample.photos)
            rgb = sample.photos[chosen].astype(np.float32) / 255.0
            ids = sample.mask.astype(np.uint8)
            height = sample.height_target().astype(np.float64)
            canvas = canvases.photo(shard, sample.key, chosen) if canvases is not None else None
            if scale != 1.0:
                rows, cols = ids.shape
                size = (round(cols * scale), round(rows * scale))
                rgb = np.clip(shrink_area(rgb, size), 0.0, 1.0)
                pick = (np.arange(size[1])[:, None] * rows // size[1], np.arange(size[0])[None, :] * cols // size[0])
                ids = np.where(shrink_area((ids > 0).astype(np.float32), size) > 0.5, ids[pick], 0).astype(np.uint8)
                height = shrink_area(height.astype(np.float32), size).astype(np.float64) * scale
                canvas = canvas_at(canvas, size) if canvas is not None else None
            mask = ids > 0
            if mask.sum() < 20:
                continue
            yield rgb, ids, canvas, reference_relief(height, mask, alpha)
            count += 1
            if count >= limit:
                return


def strip(tiles: list) -> tuple:
    """The tiles side by side: photo, instance ids (renumbered across tiles), canvas, and
    each tile's column range."""
    rgb = np.concatenate([t[0] for t in tiles], axis=1)
    offset, ids = 0, []
    for _, tile_ids, _, _ in tiles:
        ids.append(np.where(tile_ids > 0, tile_ids.astype(int) + offset, 0))
        offset += int(tile_ids.max())
    canvas = np.concatenate([t[2] for t in tiles], axis=2) if tiles[0][2] is not None else None
    edges = np.cumsum([0] + [t[0].shape[1] for t in tiles])
    return rgb, np.concatenate(ids, axis=1).astype(np.uint8), canvas, list(zip(edges[:-1], edges[1:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--tiles", type=int, default=4, help="views per strip")
    parser.add_argument("--tile-scale", type=float, default=1.0, help="each view shrunk to this share of its size")
    parser.add_argument("--zooms", default="1,2", help="the crops' zoom caps to compare (MAX_CROP_ZOOM)")
    parser.add_argument("--crop-factor", type=float, default=person_crops.CROP_FACTOR,
                        help="the crop's person height over the training persons' median (CROP_FACTOR)")
    parser.add_argument("--limit", type=int, default=100, help="views at most")
    parser.add_argument("--model", type=Path, help="another SNet file")
    args = parser.parse_args()
    person_crops.CROP_FACTOR = args.crop_factor
    networks = load_networks(model=args.model)
    alpha = networks.snet_info["loss_params"]["alpha"]
    canvases = ShardCanvases() if needs_canvas(networks.snet) else None
    tiles = list(views(args.data, args.tile_scale, alpha, canvases, args.limit))
    strips = [tiles[i:i + args.tiles] for i in range(0, len(tiles) - args.tiles + 1, args.tiles)]
    zooms = [float(z) for z in args.zooms.split(",") if z]
    methods = ["alone", "one pass"] + [f"own passes, zoom <= {z:g}" for z in zooms]
    scores = {name: [] for name in methods}
    seconds = {name: [] for name in methods}
    crops = {name: 0 for name in methods}
    for group in strips:
        rgb, ids, canvas, columns = strip(group)
        for name in methods:
            started = time.perf_counter()
            if name == "alone":
                heights = [predict_relief(t[0], t[1] > 0, networks=networks, canvas=t[2]).height for t in group]
            else:
                person_crops.MAX_CROP_ZOOM = zooms[methods.index(name) - 2] if name != "one pass" else 1.0
                prediction = predict_relief(rgb, ids > 0, networks=networks, canvas=canvas,
                                            instances=None if name == "one pass" else ids)
                crops[name] += len(prediction.person_crops)
                heights = [prediction.height[:, c0:c1] for c0, c1 in columns]
            seconds[name].append(time.perf_counter() - started)
            for height, tile in zip(heights, group):
                scores[name].append(metrics(height, tile[3], tile[1] > 0))
    print(f"{len(strips)} strips of {args.tiles} views at {args.tile_scale:g}x ({strips[0][0][0].shape[1]} px "
          f"views, strips {rgb.shape[1]}x{rgb.shape[0]}), {sum(len(s) for s in strips)} views scored, "
          f"crop factor {args.crop_factor:g}\n")
    print("| method | angular error (deg) | within 10 deg | shaded SSIM | band-pass corr. | persons' own passes | "
          "s / strip |")
    print("|---|---|---|---|---|---|---|")
    for name in methods:
        mean = {key: float(np.mean([s[key] for s in scores[name]])) for key in SCORED}
        print(f"| {name} | {mean['angular_error_deg']:.2f} | {100 * mean['within_10deg']:.1f}% | "
              f"{mean['shaded_ssim']:.3f} | {mean['bandpass_corr']:.3f} | {crops[name]} | "
              f"{np.median(seconds[name]):.2f} |")


if __name__ == "__main__":
    main()
