"""The illumination manifest (``hdri_manifest.json``): loading, path resolution, checksums.

An entry is ``{"id", "kind", "params", "source", "license", "split"}`` plus, for
``kind = "hdri_file"``, ``"path"`` and ``"sha256"``. Paths starting with ``blender:`` are
inside the installed bpy's data files (found without importing bpy); other relative paths
are relative to the manifest. ``kind = "sky"`` is Blender's procedural Sky Texture and
``kind = "overcast"`` a CIE overcast dome; both need no file. Pure Python.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
from pathlib import Path

MANIFEST_PATH = Path(__file__).resolve().parents[1] / "hdri_manifest.json"
KINDS = ("hdri_file", "sky", "overcast")
SPLITS = ("train", "validation")


class ManifestError(ValueError):
    """A bad manifest entry or a light file that is missing or fails its checksum."""


def blender_datafiles() -> Path:
    """The ``datafiles`` folder of the installed bpy wheel, located without importing it."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise ManifestError("bpy is not installed; install the datagen extra (pip install -e '.[datagen]')")
    candidates = sorted(Path(spec.origin).parent.glob("*/datafiles"))
    if not candidates:
        raise ManifestError(f"no datafiles folder beside {spec.origin}")
    return candidates[-1]


def load_manifest(path: str | Path = MANIFEST_PATH) -> list[dict]:
    """The manifest's entries, checked for shape (not yet for file checksums)."""
    path = Path(path)
    try:
        entries = json.loads(path.read_text())["illuminations"]
    except (OSError, ValueError, KeyError) as error:
        raise ManifestError(f"{path}: cannot read the illumination list ({error})") from None
    seen = set()
    for entry in entries:
        where = f"{path}: entry {entry.get('id', '?')!r}"
        for key in ("id", "kind", "params", "source", "license", "split"):
            if key not in entry:
                raise ManifestError(f"{where} lacks {key!r}")
        if entry["id"] in seen:
            raise ManifestError(f"{where}: the id appears twice")
        seen.add(entry["id"])
        if entry["kind"] not in KINDS:
            raise ManifestError(f"{where}: kind must be one of {', '.join(KINDS)}")
        if entry["split"] not in SPLITS:
            raise ManifestError(f"{where}: split must be one of {', '.join(SPLITS)}")
        if entry["kind"] == "hdri_file" and not {"path", "sha256"} <= set(entry):
            raise ManifestError(f"{where}: an hdri_file entry needs 'path' and 'sha256'")
    return entries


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


def sha256_of(path: str | Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
