"""``datagen build``: scenes -> shards, resumable, deterministic, splittable over machines.

Scene k is written as ``scene-<k>.tar`` (one shard per scene; 20 views of 256x256 are about
10 MB). A shard that exists is complete (see :mod:`relief.shards`), so a rerun of the same
command skips finished scenes and redoes an interrupted one from its start; the content of
scene k depends only on (seed, k), so the result equals an uninterrupted build. A scene
that fails (no pose free of self-intersection, persons touching, a Blender error) is
redrawn with the next attempt number, and after ``max_attempts`` it is skipped with its
reasons written to ``scene-<k>.skipped.json`` and ``build-log.jsonl``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from datagen.config import BuildConfig
from datagen.lights import resolve_lights, verify_files
from datagen.recipe import Recipe, load_recipe, recipe_differences, recipe_sha256
from relief import __version__
from relief.atomic import sha256_of, write_bytes_atomic
from relief.logs import third_party_quiet
from relief.manifest import MANIFEST_PATH, load_manifest
from relief.shards import PARTIAL_MARK, ShardWriter

BUILD_FILE = "build.json"
LOG_FILE = "build-log.jsonl"


@dataclass
class BuildReport:
    """What one ``build`` call did: scene indices built, skipped, and found already done."""

    built: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    already_done: list[int] = field(default_factory=list)


def scene_shard(out: Path, scene: int) -> Path:
    return out / f"scene-{scene:06d}.tar"


def skip_record(out: Path, scene: int) -> Path:
    return out / f"scene-{scene:06d}.skipped.json"


def build(config: BuildConfig, out: str | Path, *, progress: bool = True, manifest_path: Path = MANIFEST_PATH,
          stop_after: int | None = None, verbose: bool = False) -> BuildReport:
    """Build (or finish building) this worker's scenes of ``config`` into ``out``.

    Args:
        config: the build; its scene share is ``config.my_scenes()``.
        out: the dataset folder (shared by all workers of one dataset).
        progress: show a progress bar with ETA on stderr.
        manifest_path: the illumination manifest.
        stop_after: build at most this many scenes in this call (for benchmarks).
        verbose: let Blender, warp and anny print their log lines (silenced otherwise).
    Raises:
        ValueError: the folder holds a build with another configuration, or a light file
            fails its checksum (before anything is rendered).
    """
    out = Path(out)
    recipe = load_recipe(config.recipe)
    entries = load_manifest(manifest_path)
    lights = resolve_lights(entries, verify_files(entries, manifest_path), split=config.split)
    _claim_folder(out, config, recipe, manifest_path)

    report = BuildReport()
    todo = []
    for scene in config.my_scenes():
        if scene_shard(out, scene).exists() or skip_record(out, scene).exists():
            report.already_done.append(scene)
        else:
            todo.append(scene)
    _remove_leftovers(out, todo)
    if stop_after is not None:
        todo = todo[:stop_after]
    if not todo:
        return report

    from tqdm import tqdm

    from datagen.factory import SceneFactory

    with third_party_quiet(verbose):
        factory = SceneFactory(config, recipe, lights)
    shard_meta = {"config": config.as_dict(), "versions": factory.versions, "recipe": recipe.as_dict(),
                  "recipe_sha256": recipe_sha256(recipe)}
    bar = tqdm(todo, unit="scene", disable=not progress, file=sys.stderr, dynamic_ncols=True)
    for scene in bar:
        started = time.perf_counter()
        failures = []
        for attempt in range(config.max_attempts):
            try:
                with (
                    third_party_quiet(verbose),
                    ShardWriter(
                        scene_shard(out, scene), meta={**shard_meta, "scene": scene, "attempt": attempt}
                    ) as writer,
                ):
                    for sample in factory.samples(scene, attempt):
                        writer.add(sample)
                report.built.append(scene)
                break
            except Exception as error:
                failures.append({"attempt": attempt, "error": f"{type(error).__name__}: {error}"})
                _log(out, {"event": "attempt_failed", "scene": scene, **failures[-1]})
        else:
            write_bytes_atomic(
                skip_record(out, scene), json.dumps({"scene": scene, "failures": failures}, indent=1).encode()
            )
            _log(out, {"event": "scene_skipped", "scene": scene, "failures": failures})
            bar.write(
                f"scene {scene} skipped after {config.max_attempts} attempts: {failures[-1]['error']}", file=sys.stderr
            )
            report.skipped.append(scene)
        rss = rss_mb()
        _log(out, {"event": "scene_done", "scene": scene, "seconds": round(time.perf_counter() - started, 3),
                   "rss_mb": round(rss, 1)})
        bar.set_postfix(rss_mb=f"{rss:.0f}")
    return report


def _claim_folder(out: Path, config: BuildConfig, recipe: Recipe, manifest_path: Path) -> None:
    """Record the build in ``build.json``; refuse a folder that holds a different build.

    The record holds the configuration, the full recipe and its hash, and the manifest's
    hash. Workers of one dataset differ only in their shard index, and a build may be
    extended to more scenes (scene k depends on (seed, k) only), so neither is compared.
    """
    settings = config.as_dict()
    settings.pop("shard_index")
    settings.pop("scenes")
    record = {"config": settings, "recipe": recipe.as_dict(), "recipe_sha256": recipe_sha256(recipe),
              "manifest_sha256": sha256_of(manifest_path), "photo2relief": __version__}
    path = out / BUILD_FILE
    if path.exists():
        existing = json.loads(path.read_text())
        if "recipe" not in existing:
            raise ValueError(f"{out}: was built before recipes were recorded (see {path}); resuming it could mix two "
                             "datasets, so build into a new --out")
        if existing["recipe_sha256"] != record["recipe_sha256"]:
            changes = recipe_differences(existing["recipe"], record["recipe"])
            shown = "; ".join(changes[:3]) + (f"; and {len(changes) - 3} more" if len(changes) > 3 else "")
            raise ValueError(f"{out}: was built with another recipe ({shown}); rerun with the recipe in {path} "
                             "or choose another --out")
        if existing["config"] != record["config"] or existing["manifest_sha256"] != record["manifest_sha256"]:
            changed = sorted(k for k in record["config"] if existing["config"].get(k) != record["config"][k])
            what = f"options {', '.join(changed)}" if changed else "illumination manifest"
            raise ValueError(f"{out}: holds a build with other {what} (see {path}); "
                             "rerun with the same options or choose another --out")
        return
    out.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, json.dumps(record, indent=1, sort_keys=True).encode())


def _remove_leftovers(out: Path, scenes: list[int]) -> None:
    """Delete temporary files of interrupted writers of the scenes about to be built."""
    wanted = {f"scene-{scene:06d}" for scene in scenes}
    for leftover in out.glob(f".scene-*{PARTIAL_MARK}*"):
        if leftover.name[1:].split(".")[0] in wanted:  # ".scene-000003.partial-77.tar" and its index
            leftover.unlink(missing_ok=True)


def _log(out: Path, event: dict) -> None:
    with open(out / LOG_FILE, "a") as handle:
        handle.write(json.dumps({"time": round(time.time(), 3), "pid": os.getpid(), **event}) + "\n")


def rss_mb() -> float:
    """Resident memory of this process now, MiB."""
    with open("/proc/self/statm") as handle:
        pages = int(handle.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
