"""The merged manifest of a dataset that several workers built into one folder (the array
job of ``deploy/slurm``): every scene, its shard and a checksum of its content.

The content checksum of a scene covers its samples' arrays (each member's SHA-256 from the
shard's index) and their metadata less the fields that name the build (how many scenes,
which worker of how many), which differ by design between a build split over workers and
the same build made by one process; so equal checksums mean equal samples.

numpy-free and bpy-free: it reads shard indexes and the small JSON members only.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from relief.atomic import write_bytes_atomic
from relief.shards import list_shards, read_index

MANIFEST_FILE = "dataset-manifest.json"
MANIFEST_FORMAT = "photo2relief-dataset"
MANIFEST_VERSION = 1
# The configuration fields that say how a build was split, not what it holds.
BUILD_FIELDS = ("scenes", "shard_index", "shard_count")


def scene_checksum(shard: Path) -> tuple[str, int]:
    """The content checksum of one scene's shard (hex SHA-256) and its number of samples."""
    index = read_index(shard)
    digest = hashlib.sha256()
    with open(shard, "rb") as tar:
        for member in index["members"]:
            if member["name"].endswith(".json"):
                tar.seek(member["offset"])
                meta = json.loads(tar.read(member["size"]))
                for key in BUILD_FIELDS:
                    meta.get("config", {}).pop(key, None)
                text = json.dumps(meta, sort_keys=True, separators=(",", ":"))
                digest.update(f"{member['name']}\0{hashlib.sha256(text.encode()).hexdigest()}\n".encode())
            else:
                digest.update(f"{member['name']}\0{member['sha256']}\n".encode())
    return digest.hexdigest(), len(index["samples"])


def merged_manifest(root: str | Path, scenes: int | None = None) -> dict:
    """The manifest of the dataset in ``root``: built and skipped scenes, and those of
    ``range(scenes)`` that are neither (``missing``); ``complete`` when none is missing."""
    root = Path(root)
    build = json.loads((root / "build.json").read_text()) if (root / "build.json").is_file() else {}
    built = {}
    for shard in list_shards(root):
        scene = int(shard.stem.split("-")[-1])
        checksum, samples = scene_checksum(shard)
        built[scene] = {"shard": shard.relative_to(root).as_posix(), "samples": samples, "content_sha256": checksum}
    skipped = sorted(int(p.name.split(".")[0].split("-")[-1]) for p in root.glob("scene-*.skipped.json"))
    expected = range(scenes) if scenes is not None else range(max([*built, *skipped], default=-1) + 1)
    missing = [k for k in expected if k not in built and k not in skipped]
    everything = hashlib.sha256("".join(f"{k}:{v['content_sha256']}\n" for k, v in sorted(built.items())).encode())
    return {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "recipe_sha256": build.get("recipe_sha256"),
            "config": build.get("config"), "scenes": len(expected), "built": len(built), "skipped": skipped,
            "missing": missing, "complete": not missing, "content_sha256": everything.hexdigest(),
            "shards": {str(k): v for k, v in sorted(built.items())}}


def write_manifest(root: str | Path, scenes: int | None = None) -> tuple[Path, dict]:
    """:func:`merged_manifest` written atomically to ``<root>/dataset-manifest.json``."""
    manifest = merged_manifest(root, scenes)
    path = Path(root) / MANIFEST_FILE
    write_bytes_atomic(path, json.dumps(manifest, indent=1).encode())
    return path, manifest
