"""``relief-eval DATA``: the model and the baselines against the loss-defined reference.

Every photo is predicted by :func:`relief.predict.predict_relief`, exactly as relief-predict
would at the photo's resolution, with the sample's true person mask.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

from relief.atomic import write_bytes_atomic
from relief.canvas_store import CanvasError, ShardCanvases, canvas_problem
from relief.cli.common import device_option, out_option, prepare_out, resolve_device, shards_or_exit, verbosity_options
from relief.core import shade
from relief.evaluate import (
    BASELINES,
    baseline_candidates,
    baselines,
    leave_one_out_scales,
    markdown_table,
    metrics,
    reference_relief,
    scale_terms,
    summarise,
)
from relief.model import STYLES, ModelError
from relief.networks import needs_canvas
from relief.predict import load_networks, predict_relief
from relief.shards import ShardError, iter_samples, photo_splits
from relief.sheets import contact_sheet

SHEET_CASES = 4
SHEET_COLUMNS = ("photo", "oracle", "model", "luminance (global)", "dome (global)")


def _photos(shards, alpha: float, limit: int):
    """``(shard, sample, photo index, rgb, mask, reference, light split)`` for the first
    ``limit`` views with depth and a person: one photo per view, its lights taken in turn, so
    that a limit spans many scenes (and the global scales have other scenes to be fitted on)."""
    count = index = 0
    for shard in shards:
        for sample in iter_samples(shard):
            index += 1
            mask = sample.mask > 0
            if sample.depth is None or mask.sum() < 50:
                continue
            reference = reference_relief(sample.height_target().astype(np.float64), mask, alpha)
            chosen = (index - 1) % len(sample.photos)
            yield shard, sample, chosen, sample.photos[chosen].astype(np.float32) / 255.0, mask, reference, \
                photo_splits(sample.meta)[chosen]
            count += 1
            if count >= limit:
                return


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.argument("data", type=click.Path(exists=True, file_okay=False, path_type=Path))
@out_option("Folder for eval.json, eval.md and cases.png.", default="out/eval")
@click.option("--style", type=click.Choice(STYLES), default="l2", help="Which shipped structure model to score.")
@click.option("--model", type=click.Path(exists=True, dir_okay=False, path_type=Path), help="Another SNet model file.")
@click.option("--limit", type=click.IntRange(min=1), default=200, help="At most this many photos (one per view).")
@click.option("--structure-size", type=click.IntRange(min=32, max=4096),
              help="SNet's long side for every photo [default: relief-predict's rule].")
@click.option("--body-volume", type=click.FloatRange(0.0, 1.0), default=0.0,
              help="relief-predict's --body-volume: broad shapes from the body canvas (needs relief-canvas's files).")
@click.option("--one-pass", is_flag=True,
              help="relief-predict's --one-pass: no structure pass of their own for small persons.")
@click.option("--mirror/--no-mirror", default=True,
              help="relief-predict's --mirror: SNet averaged over the photo and its mirror image.")
@device_option
@verbosity_options
def main(data, out_dir, style, model, limit, structure_size, body_volume, one_pass, mirror, device, quiet, verbose):
    """Score the relief model on held-out synthetic samples (e.g. `datagen build --split validation`)."""
    device = resolve_device(device)
    prepare_out(out_dir)
    shards = shards_or_exit(data, "evaluated")
    try:
        networks = load_networks(style=style, model=model, device=device)
    except ModelError as error:
        raise click.ClickException(str(error)) from None
    alpha = networks.snet_info["loss_params"]["alpha"]
    # A conditioned SNet gets each photo's canvases as relief-canvas stored them (made by
    # the detectors, as at prediction; the true mask only chose the faces' boxes).
    canvases = ShardCanvases() if needs_canvas(networks.snet) or body_volume > 0 else None
    if canvases is not None:
        problems = [problem for problem in map(canvas_problem, shards) if problem]
        if problems:
            variant = networks.snet_info.get("network", {}).get("variant")
            why = f"the model {variant} takes canvases" if needs_canvas(networks.snet) else \
                "--body-volume reads the body canvas"
            raise click.ClickException(f"{problems[0]} ({why}; {len(problems)} of {len(shards)} shards lack sound "
                                       "ones)")
    try:
        # Pass 1: each baseline's least-squares scale terms, summed per scene, so that its
        # global scale for a photo is fitted on the other scenes' photos only.
        terms: dict = {}
        for _, sample, _, rgb, mask, reference, _ in _photos(shards, alpha, limit):
            scene = terms.setdefault(sample.meta.get("scene", sample.key), {name: [0.0, 0.0] for name in BASELINES})
            for name, candidate in baseline_candidates(rgb, mask).items():
                numerator, denominator = scale_terms(candidate, reference, mask)
                scene[name][0] += numerator
                scene[name][1] += denominator
        # Pass 2: score the model (what relief-predict makes of the photo) and the baselines.
        rows, cases = [], []
        for shard, sample, chosen, rgb, mask, reference, split in _photos(shards, alpha, limit):
            scales = leave_one_out_scales(terms, sample.meta.get("scene", sample.key))
            canvas = canvases.photo(shard, sample.key, chosen) if canvases is not None else None
            # The true instance ids stand for the detectors' (relief-predict's persons).
            prediction = predict_relief(rgb, mask, networks=networks, structure_size=structure_size,
                                        canvas=canvas, body_volume=body_volume,
                                        instances=None if one_pass else sample.mask, mirror=mirror).height
            methods = {"model": prediction, **baselines(rgb, mask, reference, scales)}
            row = {name: metrics(relief, reference, mask) for name, relief in methods.items()}
            framing = (sample.meta.get("camera") or {}).get("framing", "unknown")
            persons = int(len(np.unique(sample.mask)) - 1)
            rows.append({"light_split": split, "framing": framing, "persons": persons, "metrics": row})
            cases.append((row["model"]["angular_error_deg"], sample.key, rgb, methods))
    except (ShardError, CanvasError) as error:
        raise click.ClickException(str(error)) from None
    if not rows:
        raise click.ClickException(f"{data}: no samples with depth and a person to evaluate")
    summary = summarise([r["metrics"] for r in rows])
    breakdowns = {key: {str(value): summarise([r["metrics"] for r in rows if r[key] == value])
                        for value in sorted({r[key] for r in rows}, key=str)}
                  for key in ("light_split", "framing", "persons")}
    counts = {key: {str(value): sum(r[key] == value for r in rows) for value in {r[key] for r in rows}}
              for key in ("light_split", "framing", "persons")}
    table = markdown_table(summary, len(rows))
    for key, title in (("framing", "framing"), ("persons", "persons in the photo")):
        for value, part in breakdowns[key].items():
            table += "\n" + markdown_table(part, counts[key][value], title=f"By {title}: {value} "
                                            f"({counts[key][value]} photos).")
    click.echo(table)
    write_bytes_atomic(out_dir / "eval.json", json.dumps({
        "data": str(data), "photos": len(rows), "model": networks.model_id,
        "structure_size": structure_size or "relief-predict's rule (relief.predict.structure_side)",
        "body_volume": body_volume, "one_pass": one_pass, "mirror": mirror,
        "canvases": "relief-canvas's files beside the shards" if canvases is not None else None, "summary": summary,
        "by_light_split": breakdowns["light_split"], "by_framing": breakdowns["framing"],
        "by_persons": breakdowns["persons"], "photos_by": counts,
        "global_scales": ("per scene, fitted on the other scenes' photos (leave one scene out)" if len(terms) > 1 else
                          "fitted on the scored photos themselves: they come from one scene"),
    }, indent=2).encode())
    write_bytes_atomic(out_dir / "eval.md", table.encode())
    cases.sort(key=lambda case: case[0])
    chosen = cases[:SHEET_CASES] + cases[-SHEET_CASES:]
    contact_sheet([[rgb] + [shade(methods[name]) for name in SHEET_COLUMNS[1:]] for _, _, rgb, methods in chosen],
                  [f"{key}: model {error:.1f} deg" for error, key, _, _ in chosen], out_dir / "cases.png",
                  columns=list(SHEET_COLUMNS))
    click.echo(f"{len(rows)} photo(s) of {data} scored; report in {out_dir / 'eval.json'}", err=True)
    sys.exit(0)
