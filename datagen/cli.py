"""The ``datagen`` command: build, verify and preview synthetic datasets."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import click

from datagen.config import BuildConfig, RenderSettings
from relief.cli.common import fail, out_option, prepare_out, shards_or_exit, write_report
from relief.shards import verify_dataset


@click.group(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
def main():
    """Build and check Photo2Relief's synthetic datasets."""


@main.command()
@click.option(
    "--scenes", type=click.IntRange(min=1), required=True, help="Number of scenes in the dataset (indices 0..N-1)."
)
@out_option("Dataset folder.", dest="out", default="data/synthetic")
@click.option(
    "--resolution",
    type=click.IntRange(min=16, max=8192),
    default=RenderSettings.resolution,
    help="Square image side, pixels.",
)
@click.option("--views", type=click.IntRange(min=1), help="Viewpoints per scene [default: the recipe's, 20].")
@click.option("--photos-per-view", "--illuminations", "photos_per_view", type=click.IntRange(min=1),
              help="Illuminations (photos) per view [default: the recipe's, 3].")
@click.option("--samples", type=click.IntRange(min=1), default=RenderSettings.samples, help="Cycles samples per pixel.")
@click.option("--seed", type=int, default=0, help="Dataset seed; scene k depends on (seed, k) only.")
@click.option("--recipe", default="default", help="A recipe name in blender_scenes/ or a TOML path.")
@click.option(
    "--split", type=click.Choice(["train", "validation"]), default="train", help="Which lights of the manifest to use."
)
@click.option("--shard-index", type=click.IntRange(min=0), default=0, help="This worker's index (0-based) ...")
@click.option(
    "--shard-count", type=click.IntRange(min=1), default=1, help="... of this many workers sharing the scenes."
)
@click.option("--quiet", "--no-progress", "no_progress", is_flag=True, help="No progress bar.")
@click.option("--verbose", is_flag=True, help="Also show Blender's, warp's and anny's log lines.")
def build(
    scenes,
    out,
    resolution,
    views,
    photos_per_view,
    samples,
    seed,
    recipe,
    split,
    shard_index,
    shard_count,
    no_progress,
    verbose,
):
    """Render scenes of posed people into shards; rerun the same command to resume."""
    from datagen.build import build as run_build
    from datagen.recipe import load_recipe

    if shard_index >= shard_count:
        raise click.UsageError(f"--shard-index {shard_index} must be below --shard-count {shard_count}")
    try:
        load_recipe(recipe)
    except ValueError as error:
        raise click.BadParameter(str(error), param_hint="--recipe") from None
    prepare_out(out)
    config = BuildConfig(scenes=scenes, seed=seed, recipe=recipe, views=views, photos_per_view=photos_per_view,
                         split=split, shard_index=shard_index, shard_count=shard_count,
                         render=replace(RenderSettings(), resolution=resolution, samples=samples))
    try:
        config.my_scenes()
        report = run_build(config, out, progress=not no_progress, verbose=verbose)
    except ValueError as error:
        raise click.ClickException(str(error)) from None
    summary = {"built": len(report.built), "skipped": report.skipped, "already_done": len(report.already_done)}
    # One report per worker: the workers of a split build share the folder.
    name = "datagen-build" if shard_count == 1 else f"datagen-build-{shard_index}-of-{shard_count}"
    write_report(out, name, {"config": config.as_dict(), **summary, "built_scenes": report.built})
    click.echo(json.dumps(summary), err=True)
    sys.exit(0)


@main.command("fetch-lights")
def fetch_lights():
    """Fetch the manifest's registry light files into the cache (once; checks every checksum)."""
    from datagen.lights import fetch_light_files, verify_files
    from relief.manifest import load_manifest

    try:
        entries = load_manifest()
        fetched = fetch_light_files(entries, echo=lambda line: click.echo(line, err=True))
        files = verify_files(entries)
    except ValueError as error:
        raise click.ClickException(str(error)) from None
    click.echo(f"{len(files)} light files verified ({len(fetched)} fetched now)", err=True)


@main.command()
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--manifest", "write_merged", is_flag=True,
              help="Also write ROOT/dataset-manifest.json: every scene, its shard and its content checksum "
                   "(the merge step after a build split over workers).")
@click.option("--scenes", type=click.IntRange(min=1),
              help="The build's scene count: scenes 0..N-1 neither built nor skipped are listed as missing "
                   "(and fail) [default: up to the highest found].")
def verify(root: Path, write_merged: bool, scenes: int | None):
    """Check every shard under ROOT against its index; list bad members; exit 1 on any."""
    report = verify_dataset(root)
    bad = {shard: problems for shard, problems in report.items() if problems}
    for problems in bad.values():
        for line in problems:
            click.echo(line)
    if not report:
        fail(f"{root}: no shards found; build a dataset with `datagen build --out {root}`")
    click.echo(f"{len(report) - len(bad)} of {len(report)} shard(s) sound", err=True)
    missing = []
    if (write_merged or scenes) and report and not bad:
        from datagen.merge import merged_manifest, write_manifest

        if write_merged:
            path, manifest = write_manifest(root, scenes)
            click.echo(f"{path}: {manifest['built']} scene(s) built, {len(manifest['skipped'])} skipped, "
                       f"{len(manifest['missing'])} missing", err=True)
        else:
            manifest = merged_manifest(root, scenes)
        missing = manifest["missing"]
        if missing:
            shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
            fail(f"{root}: scene(s) {shown} neither built nor skipped; resume the build (same command) "
                 "before training on it")
    sys.exit(1 if bad or not report or missing else 0)


@main.command()
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
@out_option("Folder for the sheet(s) [default: ROOT].", dest="out", required=False)
@click.option("--rows", type=click.IntRange(min=1), default=12, help="Samples shown.")
@click.option(
    "--every", type=click.IntRange(min=1), default=1, help="Show every N-th sample (e.g. 20: one view per scene)."
)
@click.option("--random", "random_photos", type=click.IntRange(min=0), default=0,
              help="Instead: photos.png, a grid of this many random photos, and photos-targets.png, their shaded "
                   "height targets.")
@click.option("--faces", type=click.IntRange(min=0), default=0,
              help="Instead: faces.png, close-ups of this many random head-and-shoulders views' faces beside "
                   "their shaded height targets.")
@click.option("--seed", type=int, default=0, help="Which random photos (with --random or --faces).")
def preview(root: Path, out: Path | None, rows: int, every: int, random_photos: int, faces: int, seed: int):
    """Write a contact sheet of the shards in ROOT: photos, height, albedo, mask and normals per
    sample (contact-sheet.png), or with --random a grid of random photos and their targets,
    or with --faces close-ups of faces."""
    from datagen.preview import contact_sheet, face_sheet, photo_sheets
    from relief.shards import ShardError

    out = out or root
    prepare_out(out)
    shards_or_exit(root, "written")
    try:
        if random_photos:
            paths = photo_sheets(root, out / "photos.png", out / "photos-targets.png", count=random_photos, seed=seed)
        elif faces:
            sheet, found = face_sheet(root, out / "faces.png", count=faces, seed=seed)
            paths = (sheet,)
            click.echo(f"mediapipe's face detector finds a face in {100 * found:.0f}% of the head-and-shoulders photos")
        else:
            paths = (contact_sheet(root, out / "contact-sheet.png", max_rows=rows, every=every),)
    except (ValueError, ShardError) as error:
        raise click.ClickException(str(error)) from None
    write_report(out, "datagen-preview", {"root": str(root), "rows": rows, "every": every, "random": random_photos,
                                          "faces": faces, "seed": seed, "sheets": [str(path) for path in paths]})
    for path in paths:
        click.echo(str(path))
    click.echo(f"{len(paths)} sheet(s) written to {out}", err=True)
