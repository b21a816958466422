"""The shard format: the contract between ``datagen`` (writer) and ``train``/``relief-eval`` (readers).

A shard is a POSIX tar file whose members follow the WebDataset naming convention
(``<key>.<field>``, all members of one sample consecutive), so WebDataset, torchdata or a
plain ``tar`` read it as a stream, and beside it an index ``<name>.index.json`` listing each
member's offset, size and SHA-256. The tar is renamed into place last, after its index: a
``.tar`` that exists is complete. ``docs/shards.md`` is the specification.

numpy, OpenEXR and Pillow only: importing this module loads neither bpy nor torch.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tarfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
from PIL import Image

from relief.atomic import partial_writer_alive
from relief.core.targets import height_target
from relief.exr import encode_exr, read_exr

FORMAT_NAME = "photo2relief-shard"
# Version 2 records each photo's light split (``illuminations[i]["split"]``) and the
# build's recipe; version 1 shards still read (their splits come from the manifest).
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
INDEX_SUFFIX = ".index.json"
PARTIAL_MARK = ".partial-"


class ShardError(ValueError):
    """A shard that cannot be read; the message names the shard and the member."""


@dataclass
class Sample:
    """One rendered view.

    Attributes:
        key: unique name within a dataset, letters, digits, ``_`` and ``-`` (no dots).
        photos: one ``(H, W, 3)`` uint8 sRGB image per illumination.
        mask: ``(H, W)`` uint8 or uint16 instance ids, 0 = background, k = person k.
        meta: JSON-serialisable metadata. Required: ``K`` (3x3 pixel intrinsics),
            ``cam_to_world`` (4x4, OpenCV camera axes: x right, y down, z forward; metres),
            ``illuminations`` (one dict with at least ``id`` per photo, same order).
            Conventionally also ``seed``, ``config`` and ``versions``.
        depth: ``(H, W)`` float32 planar depth along the camera's z axis, metres; +inf
            where no surface was hit.
        height: ``(H, W)`` float32 height, metres, for orthographic views.
        albedo: ``(H, W, 3)`` float16 or float32 linear diffuse colour.
        normals: ``(H, W, 3)`` float16 or float32 unit normals in the camera frame (OpenCV
            axes), facing the camera (z < 0); zero where no surface.
    At least one of ``depth`` and ``height`` is present.
    """

    key: str
    photos: list[np.ndarray]
    mask: np.ndarray
    meta: dict
    depth: np.ndarray | None = None
    height: np.ndarray | None = None
    albedo: np.ndarray | None = None
    normals: np.ndarray | None = None

    def height_target(self) -> np.ndarray:
        """The ``(H, W)`` float32 training target of this view (:func:`relief.core.targets.height_target`)."""
        if self.depth is None:
            raise ValueError(f"sample {self.key} has no depth; the height target needs planar depth")
        return height_target(self.depth, self.mask, float(self.meta["K"][0][0]))


# field -> (allowed dtypes, channels: 0 for (H, W), 3 for (H, W, 3))
_ARRAY_FIELDS = {
    "depth": ((np.float32,), 0),
    "height": ((np.float32,), 0),
    "albedo": ((np.float16, np.float32), 3),
    "normals": ((np.float16, np.float32), 3),
}


def encode_sample(sample: Sample) -> list[tuple[str, bytes]]:
    """The tar members of one sample, ``(name, bytes)`` in writing order."""
    _check_sample(sample)
    members = [(f"{sample.key}.json", json.dumps(sample.meta, sort_keys=True, separators=(",", ":")).encode())]
    for index, photo in enumerate(sample.photos):
        members.append((f"{sample.key}.photo{index}.png", _encode_png(photo)))
    members.append((f"{sample.key}.mask.png", _encode_png(sample.mask)))
    for name in _ARRAY_FIELDS:
        array = getattr(sample, name)
        if array is not None:
            channel = "RGB" if array.ndim == 3 else "Y"
            members.append((f"{sample.key}.{name}.exr", encode_exr({channel: array})))
    return members


def decode_sample(key: str, members: dict[str, bytes]) -> Sample:
    """Inverse of :func:`encode_sample`; ``members`` maps field (the name after the key) to bytes."""
    meta = json.loads(members["json"])
    photos = [_decode_png(members[f"photo{i}.png"]) for i in range(len(meta["illuminations"]))]
    arrays = {}
    for name in _ARRAY_FIELDS:
        data = members.get(f"{name}.exr")
        if data is not None:
            channels, _ = read_exr(io.BytesIO(data))
            (arrays[name],) = channels.values()
    return Sample(key=key, photos=photos, mask=_decode_png(members["mask.png"]), meta=meta, **arrays)


class ShardWriter:
    """Write one shard atomically; use as a context manager.

    >>> with ShardWriter("out/shard-000000.tar", meta={"config": {}}) as writer:  # doctest: +SKIP
    ...     writer.add(sample)

    Members go to a temporary ``.<name>.partial-<pid>.tar`` beside the target. On a clean
    exit the index is written (atomically) and then the tar is renamed into place; on an
    exception, or if the process is killed, only the temporary file may remain and no
    ``<name>.tar`` appears. Tar headers carry no time or owner, so equal samples give
    byte-identical shards.
    """

    def __init__(self, path: str | os.PathLike, *, meta: dict | None = None):
        self.path = Path(path)
        if self.path.suffix != ".tar":
            raise ValueError(f"{self.path}: a shard's name must end in .tar")
        self.meta = meta or {}
        self._tmp = self.path.with_name(f".{self.path.stem}{PARTIAL_MARK}{os.getpid()}.tar")
        self._members: list[dict] = []
        self._keys: list[str] = []
        self._tar: tarfile.TarFile | None = None

    def __enter__(self) -> "ShardWriter":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tar = tarfile.open(self._tmp, "w", format=tarfile.USTAR_FORMAT)
        return self

    def add(self, sample: Sample) -> None:
        """Append one sample; its key must be new in this shard."""
        if self._tar is None:
            raise RuntimeError("ShardWriter.add outside its with-block")
        if sample.key in self._keys:
            raise ValueError(f"{self.path}: sample key {sample.key!r} is already in this shard")
        for name, data in encode_sample(sample):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            info.mode = 0o644
            self._tar.addfile(info, io.BytesIO(data))
            # The data ends the written block run, padded to whole 512-byte blocks.
            offset = self._tar.offset - -(-len(data) // tarfile.BLOCKSIZE) * tarfile.BLOCKSIZE
            self._members.append({"name": name, "offset": offset, "size": len(data),
                                  "sha256": hashlib.sha256(data).hexdigest()})
        self._keys.append(sample.key)

    def __exit__(self, exc_type, exc, tb) -> None:
        tar, self._tar = self._tar, None
        try:
            tar.close()
            if exc_type is not None:
                return
            with open(self._tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            index = {
                "format": FORMAT_NAME,
                "version": FORMAT_VERSION,
                "shard": self.path.name,
                "tar_size": self._tmp.stat().st_size,
                "samples": self._keys,
                "members": self._members,
                "meta": self.meta,
            }
            index_path = index_path_for(self.path)
            index_tmp = index_path.with_name(f".{index_path.name}{PARTIAL_MARK}{os.getpid()}")
            index_tmp.write_text(json.dumps(index, indent=1, sort_keys=True))
            with open(index_tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            os.replace(index_tmp, index_path)
            os.replace(self._tmp, self.path)  # the commit point
        finally:
            self._tmp.unlink(missing_ok=True)


def write_shard(path: str | os.PathLike, samples: Iterable[Sample], *, meta: dict | None = None) -> Path:
    """Write ``samples`` to the shard ``path`` atomically; returns the path."""
    with ShardWriter(path, meta=meta) as writer:
        for sample in samples:
            writer.add(sample)
    return Path(path)


def index_path_for(shard: str | os.PathLike) -> Path:
    """``<name>.index.json`` for the shard ``<name>.tar``."""
    shard = Path(shard)
    return shard.with_name(shard.stem + INDEX_SUFFIX)


def read_index(shard: str | os.PathLike) -> dict:
    """The index of a shard; :class:`ShardError` if it is missing or unreadable."""
    path = index_path_for(shard)
    try:
        index = json.loads(path.read_text())
    except FileNotFoundError:
        raise ShardError(f"{shard}: index {path.name} is missing; rewrite the shard") from None
    except (OSError, ValueError) as error:
        raise ShardError(f"{shard}: index {path.name} is unreadable ({error}); rewrite the shard") from None
    if not isinstance(index, dict) or index.get("format") != FORMAT_NAME:
        raise ShardError(f"{shard}: index {path.name} is not a {FORMAT_NAME} index; rewrite the shard")
    if index.get("version") not in READABLE_VERSIONS:
        raise ShardError(f"{shard}: index version {index.get('version')!r} is not one this photo2relief reads "
                         f"({', '.join(map(str, READABLE_VERSIONS))}); update photo2relief or rebuild the shard")
    missing = [key for key in ("tar_size", "samples", "members") if key not in index]
    if missing:
        raise ShardError(f"{shard}: index {path.name} lacks {', '.join(missing)}; rewrite the shard")
    return index


def photo_splits(meta: dict) -> list[str]:
    """``train`` or ``validation`` for each photo of a sample, from its metadata.

    Shards of format version 1 do not record the split; it is then looked up by light id
    in the checked-out ``hdri_manifest.json`` (lights it does not know count as ``train``),
    with one warning per process, since that manifest may differ from the one rendered.
    """
    lights = meta["illuminations"]
    if all("split" in light for light in lights):
        return [light["split"] for light in lights]
    global _MANIFEST_SPLITS
    if _MANIFEST_SPLITS is None:
        from relief.manifest import light_splits

        _MANIFEST_SPLITS = light_splits()
        warnings.warn("these shards predate recorded light splits (shard format v1); taking each light's "
                      "train/validation split from hdri_manifest.json", stacklevel=2)
    return [light.get("split") or _MANIFEST_SPLITS.get(light["id"], "train") for light in lights]


_MANIFEST_SPLITS: dict[str, str] | None = None


def list_shards(root: str | os.PathLike) -> list[Path]:
    """Complete shards (``*.tar``, temporary files excluded) under ``root``, sorted by path."""
    return sorted(p for p in Path(root).rglob("*.tar") if PARTIAL_MARK not in p.name)


def check_shards(root: str | os.PathLike) -> tuple[list[Path], list[str]]:
    """The shards under ``root`` and one line per shard that cannot be used as it is.

    A quick check for readers (training, evaluation, previews) before any work: every shard
    has a readable index and the size its index records (a truncated or replaced tar fails
    this). ``datagen verify`` checks every member's checksum too. No shard at all is a
    problem as well.
    """
    shards, problems = list_shards(root), []
    for shard in shards:
        try:
            index = read_index(shard)
        except ShardError as error:
            problems.append(str(error))
            continue
        size = shard.stat().st_size
        if size != index["tar_size"]:
            problems.append(f"{shard}: {size} bytes, its index says {index['tar_size']} (truncated or replaced); "
                            "rewrite it with datagen build (datagen verify lists every bad shard)")
    if not shards:
        problems.append(f"{root}: no shards found; build a dataset with `datagen build --out {root}`")
    return shards, problems


def iter_raw_samples(
    shard: str | os.PathLike, *, verify: bool = False, on_error=None
) -> Iterator[tuple[str, dict[str, bytes]]]:
    """Stream ``(key, {field: bytes})`` per sample, in order, without decoding.

    Reads the tar sequentially (it works on pipes too). With ``verify`` every member's
    SHA-256 is checked against the index as it streams. Problems (a failed checksum, a
    truncated or corrupt tar) raise :class:`ShardError` naming the member, or, when
    ``on_error`` is given, are passed to it as one line: a sample with a bad member is then
    skipped and an unreadable rest of the shard ends it.
    """
    digests = {m["name"]: m["sha256"] for m in read_index(shard)["members"]} if verify else None
    key, members, last, bad = None, {}, None, None

    def report(message):
        if on_error is None:
            raise ShardError(message)
        on_error(message)

    try:
        with tarfile.open(shard, "r|") as tar:
            for info in tar:
                if not info.isfile():
                    continue
                member_key, _, field_name = info.name.partition(".")
                data = tar.extractfile(info).read()
                if member_key != key and key is not None:
                    if bad is None:
                        yield key, members
                    else:
                        report(bad)
                    members, bad = {}, None
                key, last = member_key, info.name
                members[field_name] = data
                if len(data) != info.size:
                    bad = f"{shard}: member {info.name} is truncated; sample {key} skipped"
                elif digests is not None and hashlib.sha256(data).hexdigest() != digests.get(info.name):
                    bad = f"{shard}: member {info.name} fails its checksum; sample {key} skipped"
    except (tarfile.TarError, OSError, EOFError) as error:
        where = f"after member {last}" if last else "at its start"
        report(f"{shard}: unreadable {where} ({error}); the rest of the shard is skipped; run `datagen verify`")
        return
    if key is not None:
        if bad is None:
            yield key, members
        else:
            report(bad)


def iter_samples(shard: str | os.PathLike, *, verify: bool = False, on_error=None) -> Iterator[Sample]:
    """Stream the samples of one shard in order, decoded to numpy arrays.

    See :func:`iter_raw_samples` for ``verify`` and ``on_error``; an undecodable sample is
    reported the same way.
    """
    for key, members in iter_raw_samples(shard, verify=verify, on_error=on_error):
        try:
            yield _decode_or_raise(shard, key, members)
        except ShardError as error:
            if on_error is None:
                raise
            on_error(str(error))


def missing_members(members: dict[str, bytes]) -> list[str]:
    """The fields a decodable sample needs that ``members`` lacks (a damaged tar header loses some)."""
    if "json" not in members:
        return ["json"]
    try:
        count = len(json.loads(members["json"])["illuminations"])
    except (ValueError, KeyError, TypeError):
        return ["json"]
    needed = ["mask.png", *(f"photo{i}.png" for i in range(count))]
    if "depth.exr" not in members and "height.exr" not in members:
        needed.append("depth.exr")
    return [name for name in needed if name not in members]


def _decode_or_raise(shard, key: str, members: dict[str, bytes]) -> Sample:
    try:
        return decode_sample(key, members)
    except (KeyError, ValueError, OSError, Image.DecompressionBombError) as error:
        raise ShardError(f"{shard}: sample {key} cannot be decoded ({error}); run `datagen verify`") from None


def iter_dataset(root_or_shards) -> Iterator[Sample]:
    """Samples of every shard of a folder (or of a list of shard paths), shard by shard."""
    shards = list_shards(root_or_shards) if isinstance(root_or_shards, (str, os.PathLike)) else list(root_or_shards)
    for shard in shards:
        yield from iter_samples(shard)


def verify_shard(shard: str | os.PathLike) -> list[str]:
    """Check a shard against its index; returns one line per problem (empty when sound).

    Detects a missing or foreign index, truncation (size or end of stream), corrupt tar
    headers, members whose bytes differ from their checksum (naming the member), and
    missing, extra or reordered members.
    """
    shard = Path(shard)
    try:
        index = read_index(shard)
    except ShardError as error:
        return [str(error)]
    problems = []
    size = shard.stat().st_size
    if size != index["tar_size"]:
        problems.append(f"{shard}: size {size} bytes, index says {index['tar_size']}: truncated or altered")
    expected = {m["name"]: m for m in index["members"]}
    seen = []
    try:
        with tarfile.open(shard, "r|") as tar:
            for info in tar:
                data = tar.extractfile(info).read() if info.isfile() else b""
                seen.append(info.name)
                entry = expected.get(info.name)
                if entry is None:
                    problems.append(f"{shard}: member {info.name} is not in the index")
                elif len(data) != entry["size"]:
                    problems.append(f"{shard}: member {info.name} has {len(data)} bytes, index says {entry['size']}")
                elif hashlib.sha256(data).hexdigest() != entry["sha256"]:
                    problems.append(f"{shard}: member {info.name} fails its checksum (corrupted)")
    except (tarfile.TarError, OSError, EOFError) as error:
        after = f"after member {seen[-1]}" if seen else "before the first member"
        following = [m["name"] for m in index["members"]][len(seen) : len(seen) + 1]
        problems.append(
            f"{shard}: unreadable {after}" + (f" (at member {following[0]})" if following else "") + f": {error}"
        )
    if not any("unreadable" in p for p in problems):
        missing = [name for name in expected if name not in seen]
        if missing:
            problems.append(f"{shard}: {len(missing)} member(s) missing, first {missing[0]}")
        elif [name for name in seen if name in expected] != list(expected):
            problems.append(f"{shard}: members are out of order")
    return problems


def verify_dataset(root: str | os.PathLike) -> dict[str, list[str]]:
    """:func:`verify_shard` for every shard under ``root``, plus leftover temporary files.

    Returns:
        shard path -> problems, for every shard and leftover (empty list when sound).
    """
    root = Path(root)
    report = {str(shard): verify_shard(shard) for shard in list_shards(root)}
    for index in sorted(root.rglob(f"*{INDEX_SUFFIX}")):
        shard = index.with_name(index.name[: -len(INDEX_SUFFIX)] + ".tar")
        if PARTIAL_MARK not in index.name and not shard.exists():
            report[str(index)] = [f"{index}: an index without its shard {shard.name} (deleted or never finished); "
                                  "delete the index or rebuild that scene"]
    for leftover in sorted(root.rglob(f"*{PARTIAL_MARK}*")):
        if partial_writer_alive(leftover):
            continue  # a build is writing it right now
        report[str(leftover)] = [
            f"{leftover}: unfinished shard left by an interrupted writer; delete it or resume the build"
        ]
    return report


def _check_sample(sample: Sample) -> None:
    where = f"sample {sample.key!r}"
    if not sample.key or "." in sample.key or "/" in sample.key:
        raise ValueError(f"{where}: a key must be non-empty and contain no '.' or '/'")
    for name in ("K", "cam_to_world", "illuminations"):
        if name not in sample.meta:
            raise ValueError(f"{where}: meta lacks {name!r}")
    if len(sample.meta["illuminations"]) != len(sample.photos) or not sample.photos:
        raise ValueError(
            f"{where}: {len(sample.photos)} photo(s) but {len(sample.meta['illuminations'])} illumination(s)"
        )
    if sample.depth is None and sample.height is None:
        raise ValueError(f"{where}: needs depth or height")
    shape = sample.mask.shape
    if sample.mask.ndim != 2 or sample.mask.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{where}: mask must be (H, W) uint8 or uint16, got {sample.mask.shape} {sample.mask.dtype}")
    for photo in sample.photos:
        if photo.shape != shape + (3,) or photo.dtype != np.uint8:
            raise ValueError(f"{where}: photos must be {shape + (3,)} uint8, got {photo.shape} {photo.dtype}")
    for name, (dtypes, channels) in _ARRAY_FIELDS.items():
        array = getattr(sample, name)
        if array is None:
            continue
        want = shape + ((channels,) if channels else ())
        if array.shape != want or array.dtype.type not in dtypes:
            allowed = " or ".join(np.dtype(d).name for d in dtypes)
            raise ValueError(f"{where}: {name} must be {want} {allowed}, got {array.shape} {array.dtype}")


def _encode_png(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    # compress_level 6 is Pillow's default; stated so the bytes do not drift with it.
    Image.fromarray(array).save(buffer, format="PNG", compress_level=6)
    return buffer.getvalue()


# A member image larger than this is refused before it is decoded (a decompression bomb).
MAX_MEMBER_PIXELS = 16_000_000


def _decode_png(data: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(data)) as image:
        if image.width * image.height > MAX_MEMBER_PIXELS:
            raise ValueError(f"a {image.width}x{image.height} image is larger than any sample holds "
                             f"({MAX_MEMBER_PIXELS // 1_000_000} megapixels)")
        return np.asarray(image)
