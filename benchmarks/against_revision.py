"""The photo job of this tree against an earlier revision's, on this machine in the same run.

This machine's speed drifts by up to 1.5x within an hour (the same job at 1024 px took
1.06 s at one moment and 1.5 s twenty minutes later), more than most changes to the job
gain; two timings taken apart say nothing. Here the two trees take turns: each round runs
the job ``--repeats`` times in a fresh process of each (the earlier revision checked out in
a temporary git worktree, imported before this tree's package by ``PYTHONPATH``), and the
ratio this / earlier is taken per round, so that a drift falls on both sides of it. Both use
this tree's shipped SNet and DNet, so that only the code differs; with ``--own-models`` each
tree runs its own shipped models (a revision whose networks this tree's files do not fit:
the v2 job of issue 25's reference, commit fc3912d). ``--recorded S``: the seconds the
revision's job took when a goal was set against it; the script also gives this tree's time
at that speed of the machine (the ratio times ``S``).

The job is ``benchmarks/predict.py``'s: the example portrait resized to ``--size`` (long
side, pixels; ``--width`` to change its aspect), to relief, STL and preview with the default
settings; each process warms up once, then times ``--repeats`` runs and gives its median.

    python benchmarks/against_revision.py [--rev 97fa052] [--size 1024] [--rounds 5] [--repeats 3]
        [--width 3000] [--own-models] [--recorded SECONDS]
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
try:
    from relief.pipeline import PhotoRunner
except ImportError:  # revisions before 2026-12-17
    from relief.cli.predict import PhotoRunner
from relief.predict import PredictConfig
photo, out, repeats = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
snet, dnet = (sys.argv[4] or None), (sys.argv[5] or None)  # empty: the tree's own shipped models
runner = PhotoRunner(PredictConfig(model=snet, detail_model=dnet, export=ExportOptions(formats=("preview", "stl"))))
runner.run(photo, out)
times = []
for _ in range(repeats):
    started = time.perf_counter()
    runner.run(photo, out)
    times.append(time.perf_counter() - started)
getattr(runner, "close", lambda: None)()
print(json.dumps({"package": relief.__file__, "seconds": sorted(times)[len(times) // 2]}))
"""


def job_seconds(tree: Path, photo: Path, out: Path, repeats: int, own_models: bool = False) -> float:
    """The median seconds of the photo job in a fresh process importing ``tree``'s package,
    with this tree's shipped models or (``own_models``) ``tree``'s."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    models = ("", "") if own_models else (str(MODELS / "snet-l2.safetensors"), str(MODELS / "dnet.safetensors"))
    done = subprocess.run([sys.executable, "-c", CHILD, str(photo), str(out), str(repeats), *models],
                          env=env, capture_output=True, text=True, check=True)
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    if not answer["package"].startswith(str(tree)):
        raise RuntimeError(f"the job imported {answer['package']}, not the package of {tree}")
    return answer["seconds"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", default="HEAD", help="the earlier revision (any git revision name)")
    parser.add_argument("--size", type=int, default=1024, help="the photo's long side, pixels")
    parser.add_argument("--width", type=int, default=None,
                        help="the photo's width, pixels (default: the portrait's aspect; "
                             "3000 with --size 4000 for 12 MP)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--own-models", action="store_true",
                        help="each tree with its own shipped models, not this tree's")
    parser.add_argument("--recorded", type=float, default=None,
                        help="the revision's seconds when a goal was set against it (issue 25: 1.14 for fc3912d)")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from predict import make_photo

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        earlier = tmp / "earlier"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(earlier), args.rev],
                       check=True, capture_output=True)
        try:
            width = args.width or round(args.size * 873 / 1024)
            photo = make_photo((width, args.size), tmp)
            print(f"photo job at {width}x{args.size}: this tree ({ROOT}) against {args.rev}; "
                  f"{args.rounds} rounds of {args.repeats} runs each")
            ratios, rows = [], {"earlier": [], "this": []}
            for index in range(args.rounds):
                for name, tree in (("earlier", earlier), ("this", ROOT)):
                    out = tmp / f"{name}{index}"
                    out.mkdir()
                    rows[name].append(job_seconds(tree, photo, out, args.repeats, args.own_models))
                ratios.append(rows["this"][-1] / rows["earlier"][-1])
                print(f"round {index + 1}: {args.rev} {rows['earlier'][-1]:.3f} s, this tree {rows['this'][-1]:.3f} s, "
                      f"ratio {ratios[-1]:.3f}")
            print(f"median: {args.rev} {np.median(rows['earlier']):.3f} s, this tree {np.median(rows['this']):.3f} s, "
                  f"ratio of the rounds' ratios {np.median(ratios):.3f}")
            if args.recorded is not None:
                print(f"at the machine's speed when {args.rev} took {args.recorded:g} s, this tree takes "
                      f"{np.median(ratios) * args.recorded:.3f} s (rounds {min(ratios) * args.recorded:.3f}-"
                      f"{max(ratios) * args.recorded:.3f} s)")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier)], check=False,
                           capture_output=True)


if __name__ == "__main__":
    main()
