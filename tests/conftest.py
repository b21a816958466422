"""Shared fixtures: synthetic samples for shard tests."""

import numpy as np
import pytest
from hypothesis import settings

from relief.shards import Sample

# Property tests check values, not speed: on a loaded 2-core machine one example can take
# longer than hypothesis' default 200 ms deadline, which would fail the test for nothing.
settings.register_profile("photo2relief", deadline=None)
settings.load_profile("photo2relief")


@pytest.fixture(scope="session")
def bodies():
    """anny with its proxy shells, built once for every render test (needs the datagen extra)."""
    pytest.importorskip("bpy")
    from datagen.bodies import BodyModel

    return BodyModel()


@pytest.fixture(scope="session")
def verified_lights():
    """The training-split lights with their verified files (the fetched HDRIs)."""
    from datagen.lights import resolve_lights, verify_files
    from relief.manifest import load_manifest

    entries = load_manifest()
    return resolve_lights(entries, verify_files(entries), split="train")


def make_sample(key: str, seed: int, *, size=(24, 32), photos=2) -> Sample:
    """A sample with random contents in every field, as a renderer would write it."""
    rng = np.random.default_rng(seed)
    rows, cols = size
    depth = rng.uniform(1.0, 5.0, size).astype(np.float32)
    depth[0, :3] = np.inf
    normals = rng.normal(size=size + (3,))
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    return Sample(
        key=key,
        photos=[rng.integers(0, 256, size + (3,), dtype=np.uint8) for _ in range(photos)],
        mask=rng.integers(0, 4, size, dtype=np.uint8),
        meta={
            "K": [[30.0, 0.0, cols / 2], [0.0, 30.0, rows / 2], [0.0, 0.0, 1.0]],
            "cam_to_world": np.eye(4).tolist(),
            "illuminations": [{"id": f"sky-{i}", "rotation_deg": 10.0 * i} for i in range(photos)],
            "seed": seed,
        },
        depth=depth,
        albedo=rng.random(size + (3,)).astype(np.float16),
        normals=normals.astype(np.float16),
    )


@pytest.fixture
def samples():
    return [make_sample(f"scene{i:04d}_view{j:02d}", 10 * i + j) for i in range(2) for j in range(3)]
