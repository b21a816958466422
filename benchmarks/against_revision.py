"""The photo job of this tree against an earlier revision's, on this machine in the same run.

This machine's speed drifts by up to 1.5x within an hour (the same job at 1024 px took
1.06 s at one moment and 1.5 s twenty minutes later), more than most changes to the job
gain; two timings taken apart say nothing. Here the two trees take turns: each round runs
the job ``--repeats`` times in a fresh process of each (the earlier revision checked out in
a temporary git worktree, imported before this tree's package by ``PYTHONPATH``), and the
ratio this / earlier is taken per round, so that a drift falls on both sides of it. Both use
this tree's shipped SNet and DNet (``--model``'s files), so that only the code differs.

The job is ``benchmarks/predict.py``'s: the example portrait resized to ``--size`` (long
side, pixels), to relief, STL and preview with the default settings; each process warms up
once, then times ``--repeats`` runs and gives its median.

    python benchmarks/against_revision.py [--rev 97fa052] [--size 1024] [--rounds 5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "relief" / "models" / "default"

# What each process runs: the photo job, timed (argv: photo, output folder, repeats, SNet, DNet).
CHILD = """
import json, sys, time
from pathlib import Path
import relief
from relief.export import ExportOptions
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig
photo, out, repeats, snet, dnet = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
runner = PhotoRunner(PredictConfig(model=snet, detail_model=dnet, export=ExportOptions(formats=("preview", "stl"))))
runner.run(photo, out)
times = []
for _ in range(repeats):
    started = time.perf_counter()
    runner.run(photo, out)
    times.append(time.perf_counter() - started)
runner.close()
print(json.dumps({"package": relief.__file__, "seconds": sorted(times)[len(times) // 2]}))
"""


def job_seconds(tree: Path, photo: Path, out: Path, repeats: int) -> float:
    """The median seconds of the photo job in a fresh process importing ``tree``'s package."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-c", CHILD, str(photo), str(out), str(repeats),
                           str(MODELS / "snet-l2.safetensors"), str(MODELS / "dnet.safetensors")],
                          env=env, capture_output=True, text=True, check=True)
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    if not answer["package"].startswith(str(tree)):
        raise RuntimeError(f"the job imported {answer['package']}, not the package of {tree}")
    return answer["seconds"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", default="HEAD", help="the earlier revision (any git revision name)")
    parser.add_argument("--size", type=int, default=1024, help="the photo's long side, pixels")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from predict import make_photo

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        earlier = tmp / "earlier"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(earlier), args.rev],
                       check=True, capture_output=True)
        try:
            width = round(args.size * 873 / 1024)
            photo = make_photo((width, args.size), tmp)
            print(f"photo job at {width}x{args.size}: this tree ({ROOT}) against {args.rev}; "
                  f"{args.rounds} rounds of {args.repeats} runs each")
            ratios, rows = [], {"earlier": [], "this": []}
            for index in range(args.rounds):
                for name, tree in (("earlier", earlier), ("this", ROOT)):
                    out = tmp / f"{name}{index}"
                    out.mkdir()
                    rows[name].append(job_seconds(tree, photo, out, args.repeats))
                ratios.append(rows["this"][-1] / rows["earlier"][-1])
                print(f"round {index + 1}: {args.rev} {rows['earlier'][-1]:.3f} s, this tree {rows['this'][-1]:.3f} s, "
                      f"ratio {ratios[-1]:.3f}")
            print(f"median: {args.rev} {np.median(rows['earlier']):.3f} s, this tree {np.median(rows['this']):.3f} s, "
                  f"ratio of the rounds' ratios {np.median(ratios):.3f}")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier)], check=False,
                           capture_output=True)


if __name__ == "__main__":
    main()
