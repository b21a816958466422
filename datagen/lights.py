"""The light files of the illumination manifest: path resolution and checksums.

The manifest itself (its entries and their shape) is read by :mod:`relief.manifest`. An
``hdri_file`` entry's ``path`` starting with ``blender:`` is inside the installed bpy's
data files (found without importing bpy); other relative paths are relative to the
manifest. Pure Python.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from datagen.scene import Light
from relief.atomic import sha256_of
from relief.manifest import MANIFEST_PATH, ManifestError


def blender_datafiles() -> Path:
    """The ``datafiles`` folder of the installed bpy wheel, located without importing it."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise ManifestError("bpy is not installed; install the datagen extra (pip install -e '.[datagen]')")
    candidates = sorted(Path(spec.origin).parent.glob("*/datafiles"))
    if not candidates:
        raise ManifestError(f"no datafiles folder beside {spec.origin}")
    return candidates[-1]


def resolve_path(entry: dict, manifest_path: str | Path = MANIFEST_PATH) -> Path:
    """The absolute file of an ``hdri_file`` entry."""
    raw = entry["path"]
    if raw.startswith("blender:"):
        return blender_datafiles() / raw.removeprefix("blender:")
    path = Path(raw)
    return path if path.is_absolute() else Path(manifest_path).resolve().parent / path


def verify_files(entries: list[dict], manifest_path: str | Path = MANIFEST_PATH) -> dict[str, str]:
    """Check every file entry's SHA-256; returns ``id -> absolute path``.

    Raises:
        ManifestError: naming the entry, the file and the fix, for a missing file or a
            checksum mismatch.
    """
    resolved = {}
    for entry in entries:
        if entry["kind"] != "hdri_file":
            continue
        path = resolve_path(entry, manifest_path)
        if not path.exists():
            raise ManifestError(f"{manifest_path}: light {entry['id']!r}: file {path} does not exist; fix its path")
        digest = sha256_of(path)
        if digest != entry["sha256"]:
            raise ManifestError(
                f"{manifest_path}: light {entry['id']!r}: {path} has sha256 {digest}, the manifest says "
                f"{entry['sha256']}; replace the file or update the checksum"
            )
        resolved[entry["id"]] = str(path)
    return resolved


def resolve_lights(entries: list[dict], files: dict[str, str], *, split: str | None = None) -> list[Light]:
    """Manifest entries as :class:`datagen.scene.Light` (with their verified files), optionally one split."""
    return [Light(id=e["id"], kind=e["kind"], params=e["params"], split=e["split"], sha256=e.get("sha256"),
                  file=files.get(e["id"]))
            for e in entries if split is None or e["split"] == split]
