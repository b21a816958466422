"""Benchmark of the data factory: render cost per view and photo, quality per CPU-second, memory.

Three parts, each printed:

1. Cost: one scene (scene 0 of seed 0, default recipe) with 3 views x 3 photos at 256x256
   and at 512x512 with the default render settings. Reported per view and per photo, as wall
   seconds and CPU-core-seconds (user + system time of all threads), everything included:
   body posing, scene building, the data passes, tone mapping. Goal: at most 6
   CPU-core-seconds per 256x256 photo.
2. Quality per CPU-second: one 256x256 photo rendered with several sample counts, with and
   without denoising, against a 1024-sample reference rendered in the same run; PSNR of the
   8-bit photos. This is the measurement behind the default settings.
3. Memory: 10 consecutive scenes in one process (2 views x 1 photo at 128x128); resident
   memory after each scene, and its growth from scene 2 to scene 10 (goal: under 5%).

Prints the extrapolated cost of ``datagen build --scenes 500`` (20 views x 3 photos at
256x256) on this machine.

    python benchmarks/datagen.py [--skip-quality]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

# Run as a script, this file's folder leads sys.path and its name would shadow the datagen
# package; drop that entry before importing it.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

from datagen.bodies import BodyModel  # noqa: E402
from datagen.build import rss_mb  # noqa: E402
from datagen.config import BuildConfig, RenderSettings  # noqa: E402
from datagen.factory import SceneFactory  # noqa: E402
from datagen.lights import resolve_lights, verify_files  # noqa: E402
from datagen.recipe import load_recipe  # noqa: E402
from relief.manifest import load_manifest  # noqa: E402


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def factory(bodies, recipe, lights, **render) -> SceneFactory:
    """The build's own scene factory with these render settings (seed 0, default recipe)."""
    return SceneFactory(BuildConfig(scenes=1, render=replace(RenderSettings(), **render)), recipe, lights, bodies=bodies)


def cost(bodies, recipe, lights, resolution: int) -> dict:
    scenes = factory(bodies, recipe, lights, resolution=resolution)
    list(scenes.samples(1, views=1, photos_per_view=1))  # kernels and caches
    wall, cpu = time.perf_counter(), cpu_seconds()
    samples = list(scenes.samples(0, views=3, photos_per_view=3))
    wall, cpu = time.perf_counter() - wall, cpu_seconds() - cpu
    photos = sum(len(s.photos) for s in samples)
    return {"resolution": resolution, "persons": len(samples[0].meta["persons"]), "views": len(samples),
            "photos": photos, "wall_per_view": wall / len(samples), "wall_per_photo": wall / photos,
            "cpu_per_view": cpu / len(samples), "cpu_per_photo": cpu / photos}


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def quality(bodies, recipe, lights) -> list[dict]:
    # The adaptive sampler is off in the reference so that every pixel gets its samples.
    reference_scenes = factory(bodies, recipe, lights, samples=1024, denoise=False, adaptive_threshold=0.0)
    (reference,) = reference_scenes.samples(0, views=1, photos_per_view=1)
    rows = []
    for samples, denoise in [(4, True), (8, True), (16, True), (32, True), (64, True), (16, False), (64, False), (256, False)]:
        scenes = factory(bodies, recipe, lights, samples=samples, denoise=denoise)
        list(scenes.samples(0, views=1, photos_per_view=1))  # warm
        cpu = cpu_seconds()
        (out,) = scenes.samples(0, views=1, photos_per_view=1)
        rows.append({"samples": samples, "denoise": denoise, "cpu_seconds": cpu_seconds() - cpu,
                     "psnr_db": psnr(out.photos[0], reference.photos[0])})
    return rows


def memory(bodies, recipe, lights) -> list[float]:
    scenes = factory(bodies, recipe, lights, resolution=128)
    rss = []
    for scene in range(10):
        list(scenes.samples(scene, views=2, photos_per_view=1))
        rss.append(rss_mb())
    return rss


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-quality", action="store_true")
    args = parser.parse_args()
    recipe = load_recipe("default")
    entries = load_manifest()
    lights = resolve_lights(entries, verify_files(entries), split="train")
    bodies = BodyModel()
    print(f"machine: {os.cpu_count()} cores; default settings: {RenderSettings()}")

    results = [cost(bodies, recipe, lights, res) for res in (256, 512)]
    for r in results:
        print(f"{r['resolution']}x{r['resolution']} ({r['persons']} persons, {r['views']} views, {r['photos']} photos): "
              f"{r['wall_per_view']:.2f} s/view, {r['wall_per_photo']:.2f} s/photo wall; "
              f"{r['cpu_per_view']:.2f} / {r['cpu_per_photo']:.2f} CPU-core-s per view / photo")
    r256 = results[0]
    print(f"goal <= 6 CPU-core-s per 256x256 photo: measured {r256['cpu_per_photo']:.2f} "
          f"(ratio to goal {r256['cpu_per_photo'] / 6.0:.2f})")
    hours = 500 * 20 * r256["wall_per_view"] / 3600
    print(f"extrapolated datagen build --scenes 500 (20 views x 3 photos, 256x256) on this machine: {hours:.1f} h wall, "
          f"{500 * 60 * r256['cpu_per_photo'] / 3600:.1f} CPU-core-hours")

    if not args.skip_quality:
        rows = quality(bodies, recipe, lights)
        print("quality at 256x256 against a 1024-sample reference (same run):")
        for row in rows:
            print(f"  samples {row['samples']:4d} denoise {'on ' if row['denoise'] else 'off'}: "
                  f"{row['cpu_seconds']:6.2f} CPU-core-s, PSNR {row['psnr_db']:5.1f} dB")

    rss = memory(bodies, recipe, lights)
    growth = (rss[-1] - rss[1]) / rss[1] * 100
    print("resident memory after each of 10 scenes (MiB): " + ", ".join(f"{v:.0f}" for v in rss))
    print(f"growth from scene 2 to scene 10: {growth:+.1f}% (goal: under 5%)")


if __name__ == "__main__":
    main()
