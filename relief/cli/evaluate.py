"""``relief-eval DATA``: the model and the baselines against the loss-defined reference."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np
from PIL import Image, ImageDraw

from relief.atomic import atomic_path, write_bytes_atomic
from relief.core import shade
from relief.core.targets import height_target
from relief.evaluate import baselines, markdown_table, metrics, reference_relief, summarise
from relief.model import STYLES, ModelError
from relief.predict import PredictConfig, Predictor, flatten_background

SHEET_CASES = 4


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.argument("data", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("out/eval"))
@click.option("--style", type=click.Choice(STYLES), default="l2")
@click.option("--model", type=click.Path(path_type=Path), help="Another SNet model file.")
@click.option("--limit", type=int, default=200, help="At most this many photos.")
def main(data, out_dir, style, model, limit):
    """Score the relief model on held-out synthetic samples (e.g. `datagen build --split validation`)."""
    from relief.shards import iter_dataset

    try:
        predictor = Predictor(PredictConfig(style=style, model=str(model) if model else None))
    except ModelError as error:
        raise click.ClickException(str(error)) from None
    alpha = predictor.snet_info["loss_params"]["alpha"]
    rows, cases = [], []
    for sample in iter_dataset(data):
        mask = sample.mask > 0
        if sample.depth is None or mask.sum() < 50:
            continue
        height = height_target(sample.depth, sample.mask, float(sample.meta["K"][0][0])).astype(np.float64)
        reference = reference_relief(height, mask, alpha)
        for photo in sample.photos:
            rgb = photo.astype(np.float32) / 255.0
            prediction = flatten_background(predictor.run_network(predictor.snet, rgb, mask), mask)
            methods = {"model": prediction, **baselines(rgb, mask, reference)}
            row = {name: metrics(relief, reference, mask) for name, relief in methods.items()}
            rows.append(row)
            cases.append((row["model"]["angular_error_deg"], f"{sample.key}", rgb, mask, methods))
            if len(rows) >= limit:
                break
        if len(rows) >= limit:
            break
    if not rows:
        raise click.ClickException(f"{data}: no samples with depth and a person to evaluate")
    summary = summarise(rows)
    table = markdown_table(summary, len(rows))
    click.echo(table)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out_dir / "eval.json", json.dumps({"data": str(data), "photos": len(rows), "model": predictor.model_id,
                                                          "summary": summary}, indent=2).encode())
    write_bytes_atomic(out_dir / "eval.md", table.encode())
    cases.sort(key=lambda case: case[0])
    _sheet(cases[:SHEET_CASES] + cases[-SHEET_CASES:], out_dir / "cases.png")
    sys.exit(0)


def _sheet(cases, out: Path) -> None:
    """Best cases first, worst last: photo, reference, model, luminance and dome, shaded."""
    size = cases[0][2].shape[0]
    columns = ("photo", "oracle", "model", "luminance", "dome")
    sheet = Image.new("RGB", (size * len(columns), len(cases) * (size + 14)), (30, 30, 30))
    draw = ImageDraw.Draw(sheet)
    for index, (error, key, rgb, _mask, methods) in enumerate(cases):
        y = index * (size + 14)
        draw.text((3, y + 1), f"{key}: model {error:.1f} deg", fill=(235, 235, 235))
        tiles = [(rgb * 255).astype(np.uint8)] + [
            (np.repeat(shade(methods[name])[..., None], 3, -1) * 255).astype(np.uint8) for name in columns[1:]]
        for column, tile in enumerate(tiles):
            sheet.paste(Image.fromarray(tile), (column * size, y + 14))
    with atomic_path(out) as tmp:
        sheet.save(tmp, format="PNG")
