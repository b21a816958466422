"""The illumination manifest (``hdri_manifest.json``): its one reader and its shape checks.

An entry is ``{"id", "kind", "params", "source", "license", "split"}`` plus, for
``kind = "hdri_file"``, ``"path"`` and ``"sha256"`` (and ``"fetch"`` when the file comes
from a registry package into the cache). ``kind = "sky"`` is Blender's procedural Sky
Texture, ``kind = "overcast"`` a CIE overcast dome and ``kind = "softbox"`` a round bright
source on a dim surround; they need no file.
``split`` says whether photos under the light are for training or validation.

This is the base layer's copy of the format: ``datagen`` resolves and verifies the files
(:mod:`datagen.lights`); readers of old shards, which do not record each light's split,
look the split up here. Pure Python.
"""

from __future__ import annotations

import json
from pathlib import Path

MANIFEST_PATH = Path(__file__).resolve().parents[1] / "hdri_manifest.json"
KINDS = ("hdri_file", "sky", "overcast", "softbox")
SPLITS = ("train", "validation")


class ManifestError(ValueError):
    """A bad manifest entry or a light file that is missing or fails its checksum."""


def load_manifest(path: str | Path = MANIFEST_PATH) -> list[dict]:
    """The manifest's entries, checked for shape (not for file checksums)."""
    path = Path(path)
    try:
        entries = json.loads(path.read_text())["illuminations"]
    except (OSError, ValueError, KeyError, TypeError) as error:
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


def light_splits(path: str | Path = MANIFEST_PATH) -> dict[str, str]:
    """``light id -> split`` of every entry of a manifest."""
    return {entry["id"]: entry["split"] for entry in load_manifest(path)}
