"""Tiny synthetic training shards: shaded domes (persons) in front of a wall, written with the shard writer."""

from pathlib import Path

import numpy as np

from relief.shards import Sample, write_shard

TRAIN_LIGHTS = ("hdri-city", "sky-clear-sun20")
VALIDATION_LIGHT = "hdri-courtyard"


def dome_sample(key: str, rng: np.random.Generator, size: int = 48, photos: int = 2, scene: int = 0,
                record_split: bool = True) -> Sample:
    """One view: 1-2 ellipsoidal 'persons' 0.2-0.4 m deep, 3 m from the camera, lit from a random side.

    ``record_split`` False writes the light entries as shard format v1 did, without their split.
    """
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    depth = np.full((size, size), 3.5)
    mask = np.zeros((size, size), np.uint8)
    normal_x = np.zeros((size, size))
    normal_y = np.zeros((size, size))
    for person in range(1, int(rng.integers(1, 3)) + 1):
        cu, cv = rng.uniform(0.3, 0.7) * size, rng.uniform(0.35, 0.65) * size
        ru, rv = rng.uniform(0.12, 0.22) * size, rng.uniform(0.25, 0.35) * size
        r2 = ((u - cu) / ru) ** 2 + ((v - cv) / rv) ** 2
        inside = r2 < 1
        bulge = np.sqrt(np.clip(1 - r2, 0, 1)) * rng.uniform(0.2, 0.4)
        front = inside & (3.0 - bulge < depth)
        depth[front] = 3.0 - bulge[front]
        mask[front] = person
        dz = np.sqrt(np.clip(1 - r2, 1e-3, 1))
        normal_x[front] = ((u - cu) / ru / dz)[front]
        normal_y[front] = ((v - cv) / rv / dz)[front]
    normals = np.stack([normal_x, normal_y, -np.ones_like(normal_x)], -1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    backdrop = rng.uniform(0.3, 0.7, (size, size, 1)) * rng.uniform(0.8, 1.0, 3)  # a textured wall
    albedo = np.where(mask[..., None] > 0, rng.uniform(0.3, 0.8, 3), backdrop)
    images, lights = [], []
    for index in range(photos):
        light = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-0.7, 0.2), -1.0])
        light /= np.linalg.norm(light)
        lambert = np.clip(normals @ light, 0, 1) * 0.8 + 0.2
        images.append(np.clip(albedo * lambert[..., None] * 255, 0, 255).astype(np.uint8))
        held = index == photos - 1 and rng.random() < 0.3
        light = {"id": VALIDATION_LIGHT if held else TRAIN_LIGHTS[index % 2]}
        if record_split:
            light["split"] = "validation" if held else "train"
        lights.append(light)
    f = size * 1.2
    return Sample(
        key=key,
        photos=images,
        mask=mask,
        meta={
            "K": [[f, 0, size / 2 - 0.5], [0, f, size / 2 - 0.5], [0, 0, 1]],
            "cam_to_world": np.eye(4).tolist(),
            "illuminations": lights,
            "scene": scene,
        },
        depth=depth.astype(np.float32),
        albedo=albedo.astype(np.float16),
        normals=normals.astype(np.float16),
    )


def make_training_shards(root: Path, scenes: int = 6, views: int = 8, size: int = 48, seed: int = 0,
                         record_split: bool = True) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for scene in range(scenes):
        rng = np.random.default_rng([seed, scene])
        samples = [dome_sample(f"s{scene:06d}_v{view:02d}", rng, size=size, scene=scene, record_split=record_split)
                   for view in range(views)]
        write_shard(root / f"scene-{scene:06d}.tar", samples)
    return root
