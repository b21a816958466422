"""Benchmark of the data factory: cost per photo with its breakdown, quality per CPU-second,
memory over 20 scenes, person-pixel shares per framing, and the time a full build takes.

Everything runs through :class:`datagen.factory.SceneFactory`, the build's own code.

1. Cost: scenes 0-2 of seed 0 (``--recipe``, default: the default recipe), 20 views x 3 photos each at 256x256 with the
   default render settings, and one scene at 512x512. CPU-core-seconds (user + system of all
   threads) per photo, everything included, split into describing the scene (sampling,
   posing, dressing, framing), building it in Blender, and rendering. Goal: at most 2.5
   CPU-core-seconds per 256x256 photo.
2. Quality per CPU-second: one 256x256 photo (scene 0, view 0) at several sample counts, with
   and without denoising, against a 1024-sample reference rendered in the same run; PSNR of
   the 8-bit photos.
3. Memory: 20 consecutive scenes in one process (2 views x 1 photo at 128x128), resident
   memory after each, and its growth from scene 2 to scene 20 (goal: under 5%).
4. Person-pixel share per framing over the views of part 1.

    python benchmarks/datagen_cost.py [--recipe default|v3|PATH] [--skip-quality] [--quick] [--machines N]
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from dataclasses import replace

import numpy as np

from datagen.bodies import BodyModel, PlacementError, PoseError
from datagen.build import rss_mb
from datagen.config import BuildConfig, RenderSettings
from datagen.factory import SceneFactory
from datagen.lights import resolve_lights, verify_files
from datagen.recipe import load_recipe
from relief.manifest import load_manifest


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def factory(bodies, recipe, lights, **render) -> SceneFactory:
    """The build's own scene factory with these render settings (seed 0, default recipe)."""
    return SceneFactory(
        BuildConfig(scenes=1, render=replace(RenderSettings(), **render)), recipe, lights, bodies=bodies
    )


def cost(bodies, recipe, lights, resolution: int, scenes) -> dict:
    """CPU-core-seconds of describing, building and rendering whole scenes; per-view masks too."""
    scenes_factory = factory(bodies, recipe, lights, resolution=resolution)
    list(scenes_factory.renderer.render(*describe(scenes_factory, 9, views=1, photos_per_view=1)))  # kernels, caches
    split = {"describe": 0.0, "build": 0.0, "render": 0.0}
    photos, wall, shares = 0, time.perf_counter(), {}
    renderer = scenes_factory.renderer
    for scene in scenes:
        cpu = cpu_seconds()
        description, people = describe(scenes_factory, scene)
        split["describe"] += cpu_seconds() - cpu
        cpu = cpu_seconds()
        views = renderer.render(description, people)
        first = next(views)  # the scene is built on the first view
        rendered = [first]
        after_first = cpu_seconds()
        rendered += list(views)
        split["render"] += cpu_seconds() - after_first
        # The first view's own render is about one view's share of the rest.
        per_view = (cpu_seconds() - after_first) / max(len(rendered) - 1, 1)
        split["build"] += after_first - cpu - per_view
        split["render"] += per_view
        photos += sum(len(v["photos"]) for v in rendered)
        for view, pixels in zip(description.views, rendered):
            shares.setdefault(view.shot.framing, []).append(float((pixels["mask"] > 0).mean()))
    total = sum(split.values())
    return {
        "resolution": resolution,
        "scenes": len(scenes),
        "photos": photos,
        "wall_per_photo": (time.perf_counter() - wall) / photos,
        "cpu_per_photo": total / photos,
        "split_per_photo": {k: v / photos for k, v in split.items()},
        "shares": shares,
    }


def describe(scenes_factory: SceneFactory, scene: int, **counts):
    """A scene's first attempt that can be built, as the build takes it (failed attempts cost too)."""
    for attempt in range(scenes_factory.config.max_attempts):
        try:
            return scenes_factory.describe(scene, attempt, **counts)
        except (PoseError, PlacementError):
            continue
    raise RuntimeError(f"scene {scene} cannot be built; choose another")


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0**2 / max(mse, 1e-12)))


def quality(bodies, recipe, lights) -> list[dict]:
    # The adaptive sampler is off in the reference so that every pixel gets its samples.
    reference_scenes = factory(bodies, recipe, lights, samples=1024, denoise=False, adaptive_threshold=0.0)
    description, people = describe(reference_scenes, 0, views=1, photos_per_view=1)
    (reference,) = reference_scenes.renderer.render(description, people)
    rows = []
    for samples, denoise in [
        (4, True),
        (6, True),
        (8, True),
        (12, True),
        (16, True),
        (32, True),
        (16, False),
        (64, False),
    ]:
        scenes = factory(bodies, recipe, lights, samples=samples, denoise=denoise, adaptive_min_samples=min(8, samples))
        list(scenes.renderer.render(description, people))  # warm
        cpu = cpu_seconds()
        (out,) = scenes.renderer.render(description, people)
        rows.append({"samples": samples, "denoise": denoise, "cpu_seconds": cpu_seconds() - cpu,
                     "psnr_db": psnr(out["photos"][0], reference["photos"][0])})
    return rows


def memory(bodies, recipe, lights) -> list[float]:
    scenes = factory(bodies, recipe, lights, resolution=128)
    rss = []
    for scene in range(20):
        description, people = describe(scenes, scene, views=2, photos_per_view=1)
        list(scenes.renderer.render(description, people))
        rss.append(rss_mb())
    return rss


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-quality", action="store_true")
    parser.add_argument("--recipe", default="default", help="The recipe to measure (default, v3, or a TOML path).")
    parser.add_argument("--machines", type=int, default=8, help="N for the extrapolation to N machines.")
    parser.add_argument("--quick", action="store_true",
                        help="only the 256x256 cost, on scene 0 (to compare recipes in one sitting)")
    args = parser.parse_args()
    recipe = load_recipe(args.recipe)
    print(f"recipe: {recipe.name}")
    entries = load_manifest()
    lights = resolve_lights(entries, verify_files(entries), split="train")
    bodies = BodyModel()
    print(f"machine: {os.cpu_count()} cores; default settings: {RenderSettings()}")

    r = cost(bodies, recipe, lights, 256, (0,) if args.quick else (0, 1, 2))
    split = ", ".join(f"{k} {v:.2f}" for k, v in r["split_per_photo"].items())
    print(f"256x256, {r['scenes']} scenes, {r['photos']} photos: {r['cpu_per_photo']:.2f} CPU-core-s per photo "
          f"(goal <= 2.5, ratio {r['cpu_per_photo'] / 2.5:.2f}); {split}; {r['wall_per_photo']:.2f} s wall per photo")
    for name, values in r["shares"].items():
        print(
            f"  person pixels, {name}: {100 * np.mean(values):.1f}% of the photo "
            f"(median {100 * np.median(values):.1f}%, "
            f"{len(values)} views)"
        )
    every = [v for values in r["shares"].values() for v in values]
    print(f"  person pixels, all views: {100 * np.mean(every):.1f}%")
    hours = 500 * 60 * r["wall_per_photo"] / 3600
    print(
        f"extrapolated datagen build --scenes 500 (20 views x 3 photos, 256x256): {hours:.1f} h wall on this machine, "
        f"{hours / args.machines:.1f} h on {args.machines} such machines (--shard-index/--shard-count), "
        f"{500 * 60 * r['cpu_per_photo'] / 3600:.1f} CPU-core-hours"
    )
    if args.quick:
        return
    r512 = cost(bodies, recipe, lights, 512, (0,))
    print(f"512x512, 1 scene, {r512['photos']} photos: {r512['cpu_per_photo']:.2f} CPU-core-s per photo, "
          f"{r512['wall_per_photo']:.2f} s wall per photo")

    if not args.skip_quality:
        rows = quality(bodies, recipe, lights)
        print("quality at 256x256 against a 1024-sample reference (same run):")
        for row in rows:
            print(f"  samples {row['samples']:4d} denoise {'on ' if row['denoise'] else 'off'}: "
                  f"{row['cpu_seconds']:6.2f} CPU-core-s, PSNR {row['psnr_db']:5.1f} dB")

    rss = memory(bodies, recipe, lights)
    growth = (rss[-1] - rss[1]) / rss[1] * 100
    print("resident memory after each of 20 scenes (MiB): " + ", ".join(f"{v:.0f}" for v in rss))
    print(f"growth from scene 2 to scene 20: {growth:+.1f}% (goal: under 5%)")


if __name__ == "__main__":
    main()
