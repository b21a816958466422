"""``relief-predict``: a folder (or list) of photos of people to finished reliefs.

One bad photo is reported in one line and skipped; the exit code is 1 when any failed and
a final line says how many. The networks load once per run.
"""

from __future__ import annotations

import json
import math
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
from relief.cli.common import (CONTEXT, device_option, export_from, export_options, fail, out_option, prepare_out,
                               remove_outputs, resolve_device, show_progress, third_party_quiet, verbosity_options,
                               write_report)
from relief.export import ExportOptions, ExportReport, export_relief
from relief.io import InputError, write_grey_png
from relief.logs import quiet_process
from relief.masks import INSTANCES_SUFFIX, MASK_SUFFIX, choose_mask, keep_persons, write_instances_png
from relief.persons import PersonSegmenter
from relief.model import STYLES, ModelError
from relief.photos import PHOTO_SUFFIXES, read_photo
from relief.predict import PredictConfig, load_networks, predict_relief
from relief.sheets import contact_sheet

SHEET_THUMB = 200


# Files relief-predict writes; a folder of photos that holds its own outputs skips them.
OUTPUT_ENDINGS = (MASK_SUFFIX, ".preview.png", ".relief.png", INSTANCES_SUFFIX, "contact-sheet.png")


def collect_photos(inputs: list[Path], out_dir: Path | None = None) -> tuple[list[Path], list[str]]:
    """The photos named, and every photo in named folders (sorted), masks and our outputs excluded.

    Returns the photos and one line per input that is refused before any work: a missing
    path, a second photo with the stem of an earlier one (its outputs would overwrite them).
    """
    photos, problems, stems = [], [], {}
    for item in inputs:
        if item.is_dir():
            found = sorted(p for p in item.iterdir() if p.suffix.lower() in PHOTO_SUFFIXES and p.is_file()
                           and not p.name.endswith(OUTPUT_ENDINGS) and not p.name.startswith("."))
            if not found:
                problems.append(f"{item}: is a folder without photos ({', '.join(PHOTO_SUFFIXES)}); check the path")
                continue
        elif item.is_symlink() and not item.exists():
            problems.append(f"{item}: is a broken link (its target is missing); fix or remove the link")
            continue
        elif not item.exists():
            problems.append(f"{item}: no such file or folder; check the path")
            continue
        else:
            found = [item]
        for photo in found:
            earlier = stems.get(photo.stem)
            if earlier is not None and earlier.resolve() != photo.resolve():
                problems.append(f"{photo}: has the same name as {earlier}, whose outputs it would overwrite; "
                                "rename one of them")
                continue
            if earlier is None:
                stems[photo.stem] = photo
                photos.append(photo)
    return photos, problems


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
    instances_file: str = ""
    persons_found: int = 0
    persons_kept: list[int] = field(default_factory=list)


class PhotoRunner:
    """relief-predict's work on one photo file: read, mask, :func:`predict_relief`, write.

    Loads the networks once (and the automatic segmenter on first need, its log lines
    silenced unless ``verbose``).
    """

    def __init__(self, config: PredictConfig, *, verbose: bool = False):
        self.config, self.verbose = config, verbose
        # With --mask-only no network runs, so none is loaded.
        self.networks = None if config.mask_only else load_networks(
            style=config.style, model=config.model, detail_model=config.detail_model, device=config.device)
        self._segmenter = None

    @property
    def model_id(self) -> dict | None:
        return None if self.networks is None else self.networks.model_id

    def segmenter(self) -> PersonSegmenter:
        if self._segmenter is None:
            with third_party_quiet(self.verbose):
                self._segmenter = PersonSegmenter(verbose=self.verbose)
        return self._segmenter

    def run(self, photo_path: Path, out_dir: Path) -> PhotoResult:
        """Relief of one photo, written to ``out_dir``; InputError for a bad photo or mask."""
        result, relief = self.relief(photo_path, out_dir)
        if relief is not None:
            self.export(result, relief, out_dir, photo_path.stem)
        return result

    def relief(self, photo_path: Path, out_dir: Path, *, persons: tuple[int, ...] | None = None
               ) -> tuple[PhotoResult, np.ndarray | None]:
        """Read, mask (written to ``out_dir``) and predict one photo: its result so far and its
        ``(H, W)`` relief (None with ``mask_only``). ``persons`` overrides the config's."""
        persons = persons if persons is not None else self.config.persons
        result = PhotoResult(photo=str(photo_path))
        started = time.perf_counter()
        photo = read_photo(photo_path)
        result.seconds["read"] = time.perf_counter() - started
        rows, cols = photo.rgb.shape[:2]
        result.size = (cols, rows)

        started = time.perf_counter()
        instances, result.mask_source = choose_mask(photo_path, photo.rgb, photo.alpha,
                                                    mask_dir=Path(self.config.mask_dir) if self.config.mask_dir else None,
                                                    segmenter_factory=self.segmenter)
        result.persons_found = int(instances.max())
        if persons:
            instances = keep_persons(instances, persons, photo_path)
        result.persons_kept = sorted(int(k) for k in np.unique(instances) if k)
        mask = instances > 0
        result.mask_file = str(out_dir / f"{photo_path.stem}{MASK_SUFFIX}")
        result.instances_file = str(out_dir / f"{photo_path.stem}{INSTANCES_SUFFIX}")
        write_grey_png(result.mask_file, mask.astype(np.float32))
        write_instances_png(result.instances_file, instances)
        result.seconds["mask"] = time.perf_counter() - started
        if self.config.mask_only:
            return result, None

        prediction = predict_relief(photo.rgb, mask, networks=self.networks, structure_size=self.config.structure_size,
                                    detail_weight=self.config.detail_weight)
        result.structure_size, result.used_detail = prediction.structure_size, prediction.used_detail
        result.seconds.update(prediction.seconds)
        return result, prediction.height

    def export(self, result: PhotoResult, relief: np.ndarray, out_dir: Path, stem: str,
               options: ExportOptions | None = None) -> None:
        """Write ``relief`` in the configured formats (or ``options``') and record it in ``result``."""
        started = time.perf_counter()
        result.export = export_relief(relief, out_dir, stem, options or self.config.export)
        result.seconds["export"] = time.perf_counter() - started


def sheet_of_results(rows: list[tuple[Path, Path, Path]], out: Path) -> None:
    """One row per photo: the photo, its mask and the shaded relief."""
    tiles = [[read_photo(photo).rgb, np.asarray(Image.open(mask).convert("RGB")), np.asarray(Image.open(preview).convert("RGB"))]
             for photo, mask, preview in rows]
    contact_sheet(tiles, [photo.name for photo, _, _ in rows], out, cell=(SHEET_THUMB, SHEET_THUMB))


@click.command(context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@out_option("Output folder.")
@click.option("--style", type=click.Choice(STYLES), default="l2", help="Which structure model: L2, L1 or normal loss.")
@click.option("--model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Another SNet model file (.safetensors with its .json beside it).")
@click.option("--detail-model", type=click.Path(exists=True, dir_okay=False, path_type=Path), help="Another DNet model file.")
@click.option("--mask-dir", type=click.Path(exists=True, file_okay=False, path_type=Path),
              help=f"Folder of masks named <stem>{MASK_SUFFIX} or <stem>.png.")
@click.option("--structure-size", type=click.IntRange(min=32, max=4096),
              help="SNet's long side, pixels (a smaller photo runs at its own size) [default: 1.5x the model's training "
                   "size, more for persons smaller than its training persons, at most 1024].")
@click.option("--detail-weight", type=float, default=1.0, help="How much detail DNet adds above the structure resolution (0 to 4).")
@click.option("--persons", "persons_text", metavar="IDS",
              help=f"Keep only these persons, by the ids of <stem>{INSTANCES_SUFFIX} (1 = leftmost), e.g. 1,3.")
@click.option("--mask-only", is_flag=True,
              help=f"Write the masks (<stem>{MASK_SUFFIX}, <stem>{INSTANCES_SUFFIX}) and the JSON, no relief: to correct "
                   "a mask and rerun with it as a sidecar.")
@device_option
@export_options
@verbosity_options
def main(inputs, out_dir, style, model, detail_model, mask_dir, structure_size, detail_weight, persons_text, mask_only,
         device, quiet, verbose, **export_params):
    """Turn photographs of people into bas-reliefs (height maps, preview, meshes)."""
    # The preview is always written: the contact sheet shows it.
    export = export_from(export_params, always=("preview",))
    if not (math.isfinite(detail_weight) and 0 <= detail_weight <= 4):
        raise click.UsageError(f"--detail-weight must be between 0 and 4, got {detail_weight}")
    persons = _persons(persons_text)
    photos, problems = collect_photos(list(inputs), out_dir)
    config = PredictConfig(style=style, model=str(model) if model else None,
                           detail_model=str(detail_model) if detail_model else None, structure_size=structure_size,
                           detail_weight=detail_weight, mask_dir=str(mask_dir) if mask_dir else None,
                           device=resolve_device(device), export=export, persons=persons, mask_only=mask_only)
    prepare_out(out_dir)
    with quiet_process(verbose):
        sys.exit(_run_photos(photos, problems, out_dir, config, quiet=quiet, verbose=verbose))


def _persons(text: str | None) -> tuple[int, ...] | None:
    """``--persons 1,3`` -> (1, 3); a usage error for anything but positive whole numbers."""
    if text is None:
        return None
    try:
        ids = tuple(sorted({int(item) for item in text.split(",") if item.strip()}))
    except ValueError:
        raise click.UsageError(f"--persons must be person ids such as 1,3 (see <stem>{INSTANCES_SUFFIX}), "
                               f"got {text!r}") from None
    if not ids or min(ids) < 1 or max(ids) > 255:
        raise click.UsageError(f"--persons must name ids from 1 to 255, got {text!r}")
    return ids


def _run_photos(photos, problems, out_dir: Path, config: PredictConfig, *, quiet: bool, verbose: bool) -> int:
    """The batch after validation; returns the exit code."""
    try:
        with third_party_quiet(verbose):
            runner = PhotoRunner(config, verbose=verbose)
    except (ModelError, RuntimeError) as error:
        fail(str(error))
        return 1
    failed, done, results = len(problems), [], {}
    for message in problems:
        fail(message)
        results[message.split(": ", 1)[0]] = {"status": "failed", "error": message}
    for photo in tqdm(photos, unit="photo", disable=not show_progress(quiet, len(photos)), file=sys.stderr, dynamic_ncols=True):
        try:
            result = runner.run(photo, out_dir)
            report = {**asdict(result), "model": runner.model_id, "version": __version__}
            write_bytes_atomic(out_dir / f"{photo.stem}.json", json.dumps(report, indent=2, default=str).encode())
        except (InputError, ValueError, OSError) as error:
            failed += 1
            remove_outputs(out_dir, photo.stem)
            text = str(error) if not isinstance(error, OSError) else f"cannot write the outputs ({error.strerror or error}); free space or choose another --out"
            tqdm.write(f"error: {text if text.startswith(str(photo)) else f'{photo}: {text}'}", file=sys.stderr)
            results[str(photo)] = {"status": "failed", "error": text}
            continue
        results[str(photo)] = {"status": "done", "report": str(out_dir / f"{photo.stem}.json")}
        done.append((photo, Path(result.mask_file), Path(result.instances_file if config.mask_only
                                                         else result.export.files["preview"])))
    summary = f"{len(done)} of {len(photos) + len(problems)} photo(s) done, {failed} failed; outputs in {out_dir}"
    try:
        if done:
            sheet_of_results(done, out_dir / "contact-sheet.png")
        write_report(out_dir, "relief-predict", {"config": asdict(config), "model": runner.model_id,
                                                 "photos": results, "summary": summary})
    except OSError as error:
        fail(f"{out_dir}: cannot write the contact sheet or report ({error.strerror or error}); free space")
        failed += 1
    click.echo(summary, err=True)
    return 1 if failed else 0
