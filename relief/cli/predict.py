"""``relief-predict``: a folder (or list) of photos of people to finished reliefs.

One bad photo is reported in one line and skipped; the exit code is 1 when any failed and
a final line says how many. The networks load once per run.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import click
import numpy as np
from PIL import Image
from tqdm import tqdm

from relief import __version__
from relief.atomic import write_bytes_atomic
from relief.export import ALL_FORMATS, DEFAULT_FORMATS, ExportOptions, ExportReport, export_relief
from relief.io import InputError, write_grey_png
from relief.masks import MASK_SUFFIX, PersonSegmenter, choose_mask
from relief.model import STYLES, ModelError
from relief.photos import PHOTO_SUFFIXES, read_photo
from relief.predict import PredictConfig, load_networks, predict_relief
from relief.sheets import contact_sheet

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


@dataclass
class PhotoResult:
    """What became of one photo (its JSON report)."""

    photo: str
    mask_source: str = ""
    size: tuple[int, int] = (0, 0)
    structure_size: tuple[int, int] = (0, 0)
    used_detail: bool = False
    seconds: dict = field(default_factory=dict)
    export: ExportReport | None = None
    mask_file: str = ""


class PhotoRunner:
    """relief-predict's work on one photo file: read, mask, :func:`predict_relief`, write.

    Loads the networks once (and the automatic segmenter on first need).
    """

    def __init__(self, config: PredictConfig):
        self.config = config
        self.networks = load_networks(style=config.style, model=config.model, detail_model=config.detail_model,
                                      device=config.device)
        self._segmenter = None

    def segmenter(self) -> PersonSegmenter:
        if self._segmenter is None:
            self._segmenter = PersonSegmenter()
        return self._segmenter

    def run(self, photo_path: Path, out_dir: Path) -> PhotoResult:
        """Relief of one photo, written to ``out_dir``; InputError for a bad photo or mask."""
        result = PhotoResult(photo=str(photo_path))
        started = time.perf_counter()
        photo = read_photo(photo_path)
        result.seconds["read"] = time.perf_counter() - started
        rows, cols = photo.rgb.shape[:2]
        result.size = (cols, rows)

        started = time.perf_counter()
        mask, result.mask_source = choose_mask(photo_path, photo.rgb, photo.alpha,
                                               mask_dir=Path(self.config.mask_dir) if self.config.mask_dir else None,
                                               segmenter_factory=self.segmenter)
        result.mask_file = str(out_dir / f"{photo_path.stem}{MASK_SUFFIX}")
        write_grey_png(result.mask_file, mask.astype(np.float32))
        result.seconds["mask"] = time.perf_counter() - started

        prediction = predict_relief(photo.rgb, mask, networks=self.networks, structure_size=self.config.structure_size,
                                    detail_weight=self.config.detail_weight)
        result.structure_size, result.used_detail = prediction.structure_size, prediction.used_detail
        result.seconds.update(prediction.seconds)

        started = time.perf_counter()
        result.export = export_relief(prediction.height, out_dir, photo_path.stem, self.config.export)
        result.seconds["export"] = time.perf_counter() - started
        return result


def sheet_of_results(rows: list[tuple[Path, Path, Path]], out: Path) -> None:
    """One row per photo: the photo, its mask and the shaded relief."""
    tiles = [[read_photo(photo).rgb, np.asarray(Image.open(mask).convert("RGB")), np.asarray(Image.open(preview).convert("RGB"))]
             for photo, mask, preview in rows]
    contact_sheet(tiles, [photo.name for photo, _, _ in rows], out, cell=(SHEET_THUMB, SHEET_THUMB))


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
        runner = PhotoRunner(config)
    except (ModelError, RuntimeError) as error:
        raise click.ClickException(str(error)) from None
    out_dir.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(out_dir / "relief-predict.json", json.dumps(
        {"version": __version__, "config": asdict(config), "model": runner.networks.model_id}, indent=2).encode())
    failed, done = 0, []
    for photo in tqdm(photos, unit="photo", disable=len(photos) < 2, file=sys.stderr):
        try:
            result = runner.run(photo, out_dir)
        except (InputError, ValueError) as error:
            failed += 1
            text = str(error)
            tqdm.write(f"error: {text if text.startswith(str(photo)) else f'{photo}: {text}'}", file=sys.stderr)
            continue
        report = {**asdict(result), "model": runner.networks.model_id, "version": __version__}
        write_bytes_atomic(out_dir / f"{photo.stem}.json", json.dumps(report, indent=2, default=str).encode())
        done.append((photo, Path(result.mask_file), Path(result.export.files["preview"])))
    if done:
        sheet_of_results(done, out_dir / "contact-sheet.png")
    click.echo(f"{len(done)} of {len(photos)} photo(s) done, {failed} failed; outputs in {out_dir}", err=True)
    sys.exit(1 if failed else 0)
