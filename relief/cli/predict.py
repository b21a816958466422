"""``relief-predict``: a folder (or list) of photos of people to finished reliefs.

One bad photo is reported in one line and skipped; the exit code is 1 when any failed and
a final line says how many. The networks load once per run.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

import click
import numpy as np
from PIL import Image, ImageDraw
from tqdm import tqdm

from relief import __version__
from relief.atomic import atomic_path, write_bytes_atomic
from relief.export import ALL_FORMATS, DEFAULT_FORMATS, ExportOptions
from relief.io import InputError
from relief.masks import MASK_SUFFIX
from relief.model import STYLES, ModelError
from relief.photos import PHOTO_SUFFIXES, read_photo
from relief.predict import PredictConfig, Predictor

SHEET_THUMB = 200


def collect_photos(inputs: list[Path]) -> list[Path]:
    """The photos named, and every photo in named folders (sorted), masks excluded."""
    photos = []
    for item in inputs:
        if item.is_dir():
            photos += sorted(p for p in item.iterdir() if p.suffix.lower() in PHOTO_SUFFIXES
                             and not p.name.endswith(MASK_SUFFIX) and not p.name.startswith("."))
        else:
            photos.append(item)
    return photos


def contact_sheet(rows: list[tuple[Path, Path, Path]], out: Path) -> None:
    """One row per photo: the photo, its mask and the shaded relief."""
    sheet = Image.new("RGB", (3 * SHEET_THUMB, len(rows) * (SHEET_THUMB + 14)), (30, 30, 30))
    draw = ImageDraw.Draw(sheet)
    for index, (photo, mask, preview) in enumerate(rows):
        y = index * (SHEET_THUMB + 14)
        draw.text((3, y + 1), photo.name, fill=(235, 235, 235))
        images = [Image.fromarray((read_photo(photo).rgb * 255).astype(np.uint8))]
        images += [Image.open(p).convert("RGB") for p in (mask, preview)]
        for column, image in enumerate(images):
            image.thumbnail((SHEET_THUMB, SHEET_THUMB))
            sheet.paste(image, (column * SHEET_THUMB + (SHEET_THUMB - image.width) // 2, y + 14))
    with atomic_path(out) as tmp:
        sheet.save(tmp, format="PNG")


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("--style", type=click.Choice(STYLES), default="l2", help="Which structure model: L2, L1 or normal loss.")
@click.option("--model", type=click.Path(path_type=Path), help="Another SNet model file (.safetensors with .json).")
@click.option("--detail-model", type=click.Path(path_type=Path), help="Another DNet model file.")
@click.option("--mask-dir", type=click.Path(file_okay=False, path_type=Path), help=f"Folder of masks named <stem>{MASK_SUFFIX} or <stem>.png.")
@click.option("--structure-size", type=int, help="SNet's long side, pixels [default: 1.5x the model's training size].")
@click.option("--detail-weight", type=float, default=1.0, help="How much detail DNet adds above the structure resolution.")
@click.option("--device", type=click.Choice(["cpu", "cuda"]), default="cpu")
@click.option("--formats", default=",".join(DEFAULT_FORMATS), help=f"Comma-separated, from {','.join(ALL_FORMATS)}.")
@click.option("--depth-mm", "relief_depth_mm", type=float, default=5.0, help="Relief depth, mm.")
@click.option("--size-mm", "long_side_mm", type=float, help="Long side, mm [default: 150].")
@click.option("--width-mm", type=float, help="Width, mm (instead of --size-mm).")
@click.option("--base-mm", type=float, default=3.0, help="Base thickness, mm.")
@click.option("--polarity", type=click.Choice(["emboss", "engrave"]), default="emboss")
@click.option("--max-triangles", type=int, default=2_000_000,
              help="Triangle budget per mesh; 0 for one vertex per pixel whatever the size.")
@click.option("--mesh-method", type=click.Choice(["grid", "adaptive"]), default="grid",
              help="How the budget is met: a coarser regular grid (fast) or Delatin's adaptive triangulation.")
def main(inputs, out_dir, style, model, detail_model, mask_dir, structure_size, detail_weight, device, formats,
         relief_depth_mm, long_side_mm, width_mm, base_mm, polarity, max_triangles, mesh_method):
    """Turn photographs of people into bas-reliefs (height maps, preview, meshes)."""
    if long_side_mm is not None and width_mm is not None:
        raise click.UsageError("give --size-mm or --width-mm, not both")
    if long_side_mm is None and width_mm is None:
        long_side_mm = 150.0
    # The preview is always written: the contact sheet shows it.
    wanted = {f.strip().lower() for f in formats.split(",") if f.strip()} | {"preview"}
    try:
        export = ExportOptions(formats=tuple(sorted(wanted)),
                               long_side_mm=long_side_mm, width_mm=width_mm, relief_depth_mm=relief_depth_mm,
                               base_mm=base_mm, polarity=polarity, max_triangles=max_triangles or None,
                               mesh_method=mesh_method)
    except ValueError as error:
        raise click.UsageError(str(error)) from None
    config = PredictConfig(style=style, model=str(model) if model else None,
                           detail_model=str(detail_model) if detail_model else None, structure_size=structure_size,
                           detail_weight=detail_weight, mask_dir=str(mask_dir) if mask_dir else None,
                           device=device, export=export)
    photos = collect_photos(list(inputs))
    if not photos:
        raise click.UsageError(f"no photos ({', '.join(PHOTO_SUFFIXES)}) in {', '.join(map(str, inputs))}")
    try:
        predictor = Predictor(config)
    except (ModelError, RuntimeError) as error:
        raise click.ClickException(str(error)) from None
    out_dir.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out_dir / "relief-predict.json", json.dumps(
        {"version": __version__, "config": asdict(config), "model": predictor.model_id}, indent=2).encode())
    failed, done = 0, []
    for photo in tqdm(photos, unit="photo", disable=len(photos) < 2, file=sys.stderr):
        try:
            result = predictor.predict(photo, out_dir)
        except (InputError, ValueError) as error:
            failed += 1
            text = str(error)
            tqdm.write(f"error: {text if text.startswith(str(photo)) else f'{photo}: {text}'}", file=sys.stderr)
            continue
        report = {**asdict(result), "model": predictor.model_id, "version": __version__}
        write_bytes_atomic(out_dir / f"{photo.stem}.json", json.dumps(report, indent=2, default=str).encode())
        done.append((photo, Path(result.mask_file), Path(result.export.files["preview"])))
    if done:
        contact_sheet(done, out_dir / "contact-sheet.png")
    click.echo(f"{len(done)} of {len(photos)} photo(s) done, {failed} failed; outputs in {out_dir}", err=True)
    sys.exit(1 if failed else 0)
