"""``datagen build``: scenes -> shards, resumable, deterministic, splittable over machines.

Scene k is written as ``scene-<k>.tar`` (one shard per scene; 20 views of 256x256 are about
10 MB). A shard that exists is complete (see :mod:`datagen.shards`), so a rerun of the same
command skips finished scenes and redoes an interrupted one from its start; the content of
scene k depends only on (seed, k), so the result equals an uninterrupted build. A scene
that fails (no pose free of self-intersection, persons touching, a Blender error) is
redrawn with the next attempt number, and after ``max_attempts`` it is skipped with its
reasons written to ``scene-<k>.skipped.json`` and ``build-log.jsonl``.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from datagen.config import BuildConfig
from datagen.lights import MANIFEST_PATH, load_manifest, sha256_of, verify_files
from datagen.recipe import load_recipe
from datagen.sampling import sample_scene
from datagen.shards import PARTIAL_MARK, Sample, ShardWriter
from relief import __version__
from relief.atomic import write_bytes_atomic

BUILD_FILE = "build.json"
LOG_FILE = "build-log.jsonl"


@dataclass
class BuildReport:
    """What one ``build`` call did."""

    built: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    already_done: list[int] = field(default_factory=list)
    seconds_per_scene: list[float] = field(default_factory=list)
    rss_mb_after_scene: list[float] = field(default_factory=list)


def scene_shard(out: Path, scene: int) -> Path:
    return out / f"scene-{scene:06d}.tar"


def skip_record(out: Path, scene: int) -> Path:
    return out / f"scene-{scene:06d}.skipped.json"


def build(config: BuildConfig, out: str | Path, *, progress: bool = True, manifest_path: Path = MANIFEST_PATH,
          stop_after: int | None = None) -> BuildReport:
    """Build (or finish building) this worker's scenes of ``config`` into ``out``.

    Args:
        config: the build; its scene share is ``config.my_scenes()``.
        out: the dataset folder (shared by all workers of one dataset).
        progress: show a progress bar with ETA on stderr.
        manifest_path: the illumination manifest.
        stop_after: build at most this many scenes in this call (for benchmarks).
    Raises:
        ValueError: the folder holds a build with another configuration, or a light file
            fails its checksum (before anything is rendered).
    """
    out = Path(out)
    recipe = load_recipe(config.recipe)
    entries = load_manifest(manifest_path)
    light_files = verify_files(entries, manifest_path)
    lights = [e for e in entries if e["split"] == config.split]
    _claim_folder(out, config, manifest_path)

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

    from datagen.blender import Renderer
    from datagen.bodies import BodyModel

    bodies = BodyModel()
    renderer = Renderer(config.render)
    versions = {**bodies.versions, **renderer.versions, "numpy": np.__version__, "photo2relief": __version__,
                "python": platform.python_version()}
    by_id = {e["id"]: e for e in entries}
    bar = tqdm(todo, unit="scene", disable=not progress, file=sys.stderr, dynamic_ncols=True)
    for scene in bar:
        started = time.perf_counter()
        failures = []
        for attempt in range(config.max_attempts):
            try:
                _build_scene(out, scene, attempt, config, recipe, lights, by_id, light_files, bodies, renderer, versions)
                report.built.append(scene)
                break
            except Exception as error:  # noqa: BLE001 - every failure is logged and retried
                failures.append({"attempt": attempt, "error": f"{type(error).__name__}: {error}"})
                _log(out, {"event": "attempt_failed", "scene": scene, **failures[-1]})
        else:
            write_bytes_atomic(skip_record(out, scene), json.dumps({"scene": scene, "failures": failures}, indent=1).encode())
            _log(out, {"event": "scene_skipped", "scene": scene, "failures": failures})
            bar.write(f"scene {scene} skipped after {config.max_attempts} attempts: {failures[-1]['error']}", file=sys.stderr)
            report.skipped.append(scene)
        seconds = time.perf_counter() - started
        rss = rss_mb()
        report.seconds_per_scene.append(seconds)
        report.rss_mb_after_scene.append(rss)
        _log(out, {"event": "scene_done", "scene": scene, "seconds": round(seconds, 3), "rss_mb": round(rss, 1)})
        bar.set_postfix(rss_mb=f"{rss:.0f}")
    return report


def _build_scene(out, scene, attempt, config, recipe, lights, by_id, light_files, bodies, renderer, versions) -> None:
    from datagen.bodies import check_clearance

    desc = sample_scene(config.seed, scene, recipe, lights, views=config.views,
                        photos_per_view=config.photos_per_view, attempt=attempt)
    people = [bodies.person(spec) for spec in desc["persons"]]
    check_clearance(people)
    persons_meta = [
        {"mask_id": i + 1, "age_group": spec["age_group"], "phenotype": spec["phenotype"],
         "pose_family": spec["pose_family"], "pose": spec["pose_candidates"][mesh.pose_index],
         "pose_candidate": mesh.pose_index, "yaw_deg": spec["yaw_deg"], "position_m": spec["position_m"],
         "appearance": spec["appearance"]}
        for i, (spec, mesh) in enumerate(zip(desc["persons"], people))
    ]
    shard_meta = {"config": config.as_dict(), "versions": versions, "scene": scene, "attempt": attempt}
    with ShardWriter(scene_shard(out, scene), meta=shard_meta) as writer:
        for view_index, arrays in enumerate(renderer.render_scene(desc, people, by_id, light_files)):
            view = desc["views"][view_index]
            illuminations = [{**photo, "kind": by_id[photo["illumination"]]["kind"],
                              "params": by_id[photo["illumination"]]["params"], "id": photo["illumination"]}
                             for photo in view["photos"]]
            meta = {
                "K": arrays["K"], "cam_to_world": arrays["cam_to_world"], "illuminations": illuminations,
                "seed": config.seed, "scene": scene, "view": view_index, "attempt": attempt,
                "render_seed": desc["render_seed"], "camera": {k: v for k, v in view.items() if k != "photos"},
                "persons": persons_meta, "ground": desc["ground"], "backdrop": desc["backdrop"],
                "recipe": desc["recipe"], "config": config.as_dict(), "versions": versions,
            }
            writer.add(Sample(key=f"s{scene:06d}_v{view_index:02d}", photos=arrays["photos"], mask=arrays["mask"],
                              meta=meta, depth=arrays["depth"], albedo=arrays["albedo"], normals=arrays["normals"]))


def _claim_folder(out: Path, config: BuildConfig, manifest_path: Path) -> None:
    """Record the build in ``build.json``; refuse a folder that holds a different build.

    Workers of one dataset differ only in their shard index, which is not compared.
    """
    record = config.as_dict()
    record.pop("shard_index")
    record = {"config": record, "manifest_sha256": sha256_of(manifest_path), "photo2relief": __version__}
    path = out / BUILD_FILE
    if path.exists():
        existing = json.loads(path.read_text())
        if existing["config"] != record["config"] or existing["manifest_sha256"] != record["manifest_sha256"]:
            raise ValueError(f"{out}: holds a build with another configuration or manifest (see {path}); "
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
