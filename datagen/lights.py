"""The light files of the illumination manifest: path resolution and checksums.

The manifest itself (its entries and their shape) is read by :mod:`relief.manifest`. An
``hdri_file`` entry's ``path`` starting with ``blender:`` is inside the installed bpy's
data files (found without importing bpy); ``cache:`` is under the project cache
(``.cache/`` or ``$PHOTO2RELIEF_CACHE``), filled by :func:`fetch_light_files` from the
registry package its ``fetch`` record names (``npm pack``, checked by the tarball's and the
file's SHA-256); other relative paths are relative to the manifest. Pure Python.
"""

from __future__ import annotations

import base64
import hashlib
import importlib.util
import tarfile
import tempfile
from pathlib import Path

from datagen.config import CACHE_ROOT
from datagen.scene import Light
from relief.atomic import sha256_of, write_bytes_atomic
from relief.manifest import MANIFEST_PATH, ManifestError
from relief.registry import RegistryError, npm_pack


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
    if raw.startswith("cache:"):
        return CACHE_ROOT / raw.removeprefix("cache:")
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
            fix = "run `datagen fetch-lights` (make does it)" if "fetch" in entry else "fix its path"
            raise ManifestError(f"{manifest_path}: light {entry['id']!r}: file {path} does not exist; {fix}")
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


def fetch_light_files(entries: list[dict], manifest_path: str | Path = MANIFEST_PATH, *, echo=print) -> list[str]:
    """Fetch every ``cache:`` light file that is missing or wrong, from its registry package.

    Idempotent: files already in the cache with the right checksum are left alone, and
    nothing is downloaded then. Each npm package is fetched once (``npm pack``), checked
    against the entry's ``tarball_sha256``, and the member decoded; every file is checked
    against its own ``sha256`` before it is renamed into place.

    Returns:
        The ids fetched.
    Raises:
        ManifestError: npm missing or failing, a checksum mismatch, or a member not found.
    """
    wanted = [e for e in entries if e["kind"] == "hdri_file" and e["path"].startswith("cache:")]
    missing = [e for e in wanted if not _has_file(e, manifest_path)]
    fetched = []
    by_package: dict[tuple[str, str], list[dict]] = {}
    for entry in missing:
        fetch = entry.get("fetch")
        if not fetch or "npm" not in fetch:
            raise ManifestError(f"{manifest_path}: light {entry['id']!r} is a cache: file without an npm fetch record")
        by_package.setdefault((fetch["npm"], fetch["tarball_sha256"]), []).append(entry)
    for (package, tarball_sha256), group in by_package.items():
        echo(f"fetching {len(group)} light file(s) from the npm package {package}")
        with tempfile.TemporaryDirectory() as tmp:
            try:
                tarball = npm_pack(package, Path(tmp), "light files")
            except RegistryError as error:
                raise ManifestError(str(error)) from None
            digest = sha256_of(tarball)
            if digest != tarball_sha256:
                raise ManifestError(f"{package}: the tarball has sha256 {digest}, the manifest says {tarball_sha256}; "
                                    "the registry's package changed: check it and update hdri_manifest.json")
            with tarfile.open(tarball) as archive:
                for entry in group:
                    _write_member(archive, entry, manifest_path)
                    fetched.append(entry["id"])
    return fetched


def _has_file(entry: dict, manifest_path) -> bool:
    path = resolve_path(entry, manifest_path)
    return path.exists() and sha256_of(path) == entry["sha256"]


def _write_member(archive: tarfile.TarFile, entry: dict, manifest_path) -> None:
    member = entry["fetch"]["member"]
    try:
        text = archive.extractfile(member).read().decode()
    except (KeyError, AttributeError):
        raise ManifestError(f"{manifest_path}: light {entry['id']!r}: {member} is not in the package") from None
    data = base64.b64decode(text.split("base64,", 1)[1].split("'", 1)[0].split('"', 1)[0])
    path = resolve_path(entry, manifest_path)
    digest = hashlib.sha256(data).hexdigest()
    if digest != entry["sha256"]:
        raise ManifestError(
            f"{manifest_path}: light {entry['id']!r}: {member} decodes to sha256 {digest}, the manifest "
            f"says {entry['sha256']}; update the checksum or the package version"
        )
    write_bytes_atomic(path, data)
