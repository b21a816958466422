"""What a body canvas from anny would cost at prediction, beside the capsule body that
relief.canvas ships (issue 25 asks to measure both before choosing).

Prints, on this machine: the size of anny's cache; the seconds to load anny (the
``anny-full`` topology with the facial actions, as datagen renders it) from that cache, and
the process's resident memory after it; one posed forward pass (skinned vertices and
bone poses) without and with a backward pass, as a fit of its bone rotations to the pose
model's landmarks would run them; and the capsule body's load and per-photo seconds
(``relief.canvas.BodyPoser``) on the example portrait, measured in the same run. The
ratio is anny's time for a fit of ``--steps`` forward and backward passes per person
against the capsule body's whole canvas.

    python benchmarks/anny_cost.py [--steps 30]
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _folder_mib(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 2 ** 20


def _capsules() -> tuple[float, float]:
    """The capsule body's load seconds and its canvas seconds on the example portrait."""
    from relief.canvas import BodyPoser
    from relief.persons import PersonSegmenter

    rgb = np.asarray(Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB"), np.float32) / 255
    instances = PersonSegmenter().instances(rgb)
    started = time.perf_counter()
    poser = BodyPoser()
    loaded = time.perf_counter() - started
    poser.canvas(rgb, instances)
    started = time.perf_counter()
    for _ in range(3):
        poser.canvas(rgb, instances)
    return loaded, (time.perf_counter() - started) / 3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=30, help="forward and backward passes in one person's fit")
    args = parser.parse_args()
    import torch
    import warp

    warp.config.quiet = True
    import anny
    import anny.paths

    from datagen.config import CACHE_ROOT

    cache = CACHE_ROOT / "anny"
    anny.paths.set_anny_cache_path(cache)
    version = getattr(anny, "__version__", "?")
    print(f"anny {version}: cache {cache} {_folder_mib(cache):.0f} MiB; torch threads {torch.get_num_threads()}")
    capsule_load, capsule_canvas = _capsules()
    print(f"capsule body (relief.canvas.BodyPoser): load {capsule_load:.2f} s, canvas of the portrait "
          f"{capsule_canvas:.3f} s; resident {_rss_mib():.0f} MiB")
    started = time.perf_counter()
    # datagen's model (its cache is the one the build made).
    model = anny.Anny(topology="anny-full", facial_actions="all")
    loaded = time.perf_counter() - started
    bones = len(model.bone_labels)
    # A small pose off the rest pose (seeded), the bone rotations a fit would start from.
    generator = torch.Generator().manual_seed(0)
    rotations = (0.05 * torch.randn((1, bones, 3), generator=generator, dtype=torch.float64)).requires_grad_()

    def pose(angles):
        # Rotation matrices from axis-angle vectors (Rodrigues), as a fit would optimise.
        theta = angles.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        k = angles / theta
        kx, ky, kz = k.unbind(-1)
        zero = torch.zeros_like(kx)
        cross = torch.stack([zero, -kz, ky, kz, zero, -kx, -ky, kx, zero], -1).reshape(*k.shape[:-1], 3, 3)
        eye = torch.eye(3, dtype=angles.dtype).expand_as(cross)
        matrix = eye + torch.sin(theta)[..., None] * cross + (1 - torch.cos(theta))[..., None] * cross @ cross
        full = torch.eye(4, dtype=angles.dtype).repeat(*k.shape[:-1], 1, 1)
        full[..., :3, :3] = matrix
        return full

    with torch.no_grad():
        model(pose_parameters=pose(rotations))
        started = time.perf_counter()
        out = model(pose_parameters=pose(rotations))
        forward = time.perf_counter() - started
    vertices = out["vertices"].shape[1]
    started = time.perf_counter()
    for _ in range(3):
        out = model(pose_parameters=pose(rotations))
        out["bone_poses"][..., :3, 3].square().sum().backward()
    step = (time.perf_counter() - started) / 3
    fit = args.steps * step
    print(f"anny anny-full: load {loaded:.2f} s, {vertices} vertices, {bones} bones; one forward {forward:.3f} s, "
          f"forward and backward {step:.3f} s; a fit of {args.steps} steps {fit:.2f} s per person "
          f"(ratio {fit / capsule_canvas:.0f} against the capsule body's whole canvas); resident {_rss_mib():.0f} MiB")


if __name__ == "__main__":
    main()
