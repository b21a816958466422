"""Benchmark of the mesh's triangulation in a worker process beside the images, against one
after the other in the photo job's process.

pydelatin holds Python's lock while it triangulates, so ``relief.export.export_relief``
hands the adaptive mesh's top to ``relief.triangulate.TriangulationWorker`` (a process of
its own) and writes the height maps and the preview meanwhile. The reference is the same
export without the worker, in the same process, alternating (``benchmarks/alternating.py``,
median of 5 rounds after a warm-up, 3 at 12 MP): the example portrait's relief at 1024 px,
2048 px and 12 MP (3000x4000), relief-predict's default formats (EXR, PNG, preview, STL)
and those of ``benchmarks/predict.py`` (preview, STL). Printed: seconds of each way, the
ratio worker / here, and whether the STL files are byte for byte the same.

With ``--job``, whole photo jobs instead (``PhotoRunner.run``, ``benchmarks/predict.py``'s
formats, preview and STL): two runners on one set of networks, one of them without the
worker, alternating, at 1024 px (5 rounds) and 12 MP (3 rounds) after a warm-up.

    python benchmarks/mesh_worker.py [--job]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from alternating import alternating
from photo_ways import SIZES
from PIL import Image

from relief.export import DEFAULT_FORMATS, ExportOptions, export_relief
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig
from relief.triangulate import TriangulationWorker

ROOT = Path(__file__).resolve().parents[1]


def jobs() -> None:
    """Whole photo jobs with and without the worker (``--job``)."""
    config = PredictConfig(export=ExportOptions(formats=("preview", "stl")))
    worker = PhotoRunner(config)
    here = PhotoRunner(config)
    here.networks = worker.networks  # the same networks, loaded once
    here.triangulator = lambda options: None  # the mesh in the job's own process, as before
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, size, repeats in (SIZES[0], SIZES[2]):
            path = tmp / f"photo-{size[0]}x{size[1]}.png"
            image.resize(size, Image.Resampling.LANCZOS).save(path)
            for name in ("here", "worker"):
                (tmp / name).mkdir(exist_ok=True)
            medians, _ = alternating({"here": lambda: here.run(path, tmp / "here"),
                                      "worker": lambda: worker.run(path, tmp / "worker")}, repeats=repeats)
            print(f"{label} job: here {medians['here']:.2f} s, worker {medians['worker']:.2f} s, "
                  f"ratio {medians['worker'] / medians['here']:.2f}", flush=True)
    worker.close()
    here.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--job", action="store_true", help="time whole photo jobs instead of the export alone")
    if parser.parse_args().job:
        jobs()
        return
    runner = PhotoRunner(PredictConfig())
    worker = TriangulationWorker()
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, size, repeats in SIZES:
            path = tmp / f"photo-{size[0]}x{size[1]}.png"
            image.resize(size, Image.Resampling.LANCZOS).save(path)
            _, relief = runner.relief(path, tmp)
            (tmp / "here").mkdir(exist_ok=True)
            (tmp / "worker").mkdir(exist_ok=True)
            for formats in (DEFAULT_FORMATS, ("preview", "stl")):
                options = ExportOptions(formats=formats)
                medians, reports = alternating({
                    "here": lambda: export_relief(relief, tmp / "here", "r", options),
                    "worker": lambda: export_relief(relief, tmp / "worker", "r", options, triangulator=worker),
                }, repeats=repeats)
                same = (tmp / "here" / "r.stl").read_bytes() == (tmp / "worker" / "r.stl").read_bytes()
                print(f"{label}, {','.join(formats)}: here {medians['here']:.3f} s, worker {medians['worker']:.3f} s, "
                      f"ratio {medians['worker'] / medians['here']:.2f}; STL identical: {same}; "
                      f"{reports['worker'].triangles} triangles", flush=True)
    worker.close()


if __name__ == "__main__":
    main()
