"""The bad-input sweep: every command given what a new user might give it.

Each case builds its inputs in a fresh folder, runs one command in this process (click's
runner, so that ~300 invocations take minutes, not the hour that ~300 interpreter starts
with torch would), and is judged by what a user sees:

- ``traceback``: an exception escaped the command;
- ``exit 0 on bad input``: a bad input or option was accepted;
- ``wrong exit``: a refusal with the wrong exit code (usage errors 2, bad inputs 1);
- ``message``: the refusal does not name the file or option, or is not one line;
- ``good input lost``: a good input in the same batch did not finish, or a good input failed;
- ``clean``: refused in one line naming the file or option, the rest finished.

``tests/test_bad_input_matrix.py`` runs every case; ``python tests/bad_inputs.py`` prints the
count by outcome (the figure for issue notes) and each case that is not clean (``--all``:
every case with the last line the user saw).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess
import sys
import tarfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
BUST = ROOT / "examples" / "bust.exr"
sys.path.insert(0, str(Path(__file__).parent))

USAGE, INPUT, OK, BATCH, EITHER = "usage", "input", "ok", "batch", "either"


@dataclass(frozen=True)
class Case:
    """One invocation: ``build(folder)`` returns the arguments; ``expect`` is how it must end.

    ``usage``: exit 2 before any work, the error names ``needle``. ``input``: exit 1, one error
    line naming ``needle``. ``batch``: like input, and ``good.json`` is in the output folder.
    ``ok``: exit 0 with the named outputs. ``either``: ok or a clean input refusal (inputs
    where both are defensible, such as a mask covering the whole photo).
    """
    id: str
    command: str
    build: Callable[[Path], list]
    expect: str
    needle: str = ""
    outputs: tuple[str, ...] = field(default=())
    # Files (globs in the case's folder) the user owns: they must end with the bytes they had.
    kept: tuple[str, ...] = field(default=())
    # A further check after the run: ``check(folder, seen)`` returns a problem or None.
    check: Callable[[Path, str], str | None] | None = None


# ---------------------------------------------------------------- inputs


def _person(width=96, height=128) -> tuple[np.ndarray, np.ndarray]:
    v, u = np.mgrid[0:height, 0:width]
    mask = ((u - width / 2) / (width * 0.2)) ** 2 + ((v - height / 2) / (height * 0.35)) ** 2 < 1
    rgb = np.where(mask[..., None], [200, 150, 120], [60, 90, 140]).astype(np.uint8)
    return rgb, mask


def photo(folder: Path, name: str, *, mask=True, size=(96, 128), mode="RGB", **save) -> Path:
    """A synthetic person photo (``mode``: any PIL mode) with its sidecar mask."""
    rgb, person = _person(*size)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    image = Image.fromarray(rgb)
    if mode == "I;16":
        image = Image.fromarray((rgb[..., 0].astype(np.uint16) * 257))
    elif mode != "RGB":
        image = image.convert(mode)
    image.save(path, **save)
    if mask:
        Image.fromarray((person * 255).astype(np.uint8)).save(folder / f"{path.stem}.mask.png")
    return path


def bomb_png_bytes(width=100_000, height=100_000) -> bytes:
    """A PNG whose header claims ``width`` x ``height`` pixels, with almost no data (a real
    one of 100000 x 100000 takes over 10 GB to make)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
            + chunk(b"IEND", b""))


def _bomb_png(path: Path, width=100_000, height=100_000) -> Path:
    """:func:`bomb_png_bytes` written to ``path``."""
    path.write_bytes(bomb_png_bytes(width, height))
    return path


def _exif_rotated(path: Path) -> Path:
    rgb, person = _person()
    image = Image.fromarray(rgb).rotate(90, expand=True)
    exif = Image.Exif()
    exif[0x0112] = 6  # orientation: rotate 90 clockwise to display
    image.save(path, exif=exif)
    Image.fromarray((person * 255).astype(np.uint8)).save(path.with_name(f"{path.stem}.mask.png"))
    return path


def bad_photo(folder: Path, kind: str) -> Path:
    """A photo input that must be refused, named ``bad.*`` (or a link or folder of that name)."""
    folder.mkdir(parents=True, exist_ok=True)
    good = photo(folder / ".src", "src.jpg", mask=False)
    png = photo(folder / ".src", "src.png", mask=False)
    path = folder / ("bad.png" if kind in ("truncated-png", "bomb", "html-as-png", "tiny", "one-pixel", "sliver")
                     else "bad.jpg")
    if kind == "truncated-jpg":
        path.write_bytes(good.read_bytes()[:300])
    elif kind == "truncated-png":
        path.write_bytes(png.read_bytes()[:200])
    elif kind == "zero-bytes":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("just some notes\n")
    elif kind == "html-as-png":
        path.write_text("<html><body>404 Not Found</body></html>")
    elif kind == "bomb":
        _bomb_png(path)
    elif kind == "folder":
        path.mkdir()
    elif kind == "dangling-link":
        path.symlink_to(folder / "nowhere.jpg")
    elif kind == "link-loop":
        path.symlink_to(path)
    elif kind == "missing":
        pass
    elif kind in ("tiny", "one-pixel", "sliver"):
        size = {"tiny": (8, 8), "one-pixel": (1, 1), "sliver": (2000, 4)}[kind]
        Image.new("RGB", size, (90, 90, 90)).save(path)
    elif kind == "no-person":
        Image.new("RGB", (128, 96), (120, 120, 120)).save(path)
    elif kind == "flipped-bytes":
        data = bytearray(good.read_bytes())
        data[2:40] = bytes(38)  # the JPEG header's tables gone
        path.write_bytes(bytes(data))
    else:
        raise ValueError(kind)
    return path


def write_bad_mask(mask_path: Path, kind: str, shape: tuple[int, int]) -> None:
    """A sidecar mask for an input of ``shape`` (rows, columns), wrong in the way ``kind`` says."""
    rows, cols = shape
    if kind == "wrong-size":
        Image.new("L", (cols // 2, rows // 2), 255).save(mask_path)
    elif kind == "empty":
        Image.new("L", (cols, rows), 0).save(mask_path)
    elif kind == "one-pixel":
        mask = np.zeros(shape, np.uint8)
        mask[rows // 2, cols // 2] = 255
        Image.fromarray(mask).save(mask_path)
    elif kind == "text":
        mask_path.write_text("not a mask")
    elif kind == "truncated":
        Image.new("L", (cols, rows), 255).save(mask_path)
        mask_path.write_bytes(mask_path.read_bytes()[:60])
    elif kind == "bomb":
        _bomb_png(mask_path)
    elif kind == "folder":
        mask_path.mkdir()
    else:
        raise ValueError(kind)


def bad_mask(folder: Path, kind: str) -> Path:
    """A good photo ``bad.png`` whose sidecar mask is wrong in the way ``kind`` says."""
    path = photo(folder, "bad.png", mask=False)
    write_bad_mask(folder / "bad.mask.png", kind, (128, 96))
    return path


def odd_good_photo(folder: Path, kind: str) -> Path:
    """A photo in a form that is unusual but fine (it must give a relief)."""
    if kind == "exif-rotated":
        folder.mkdir(parents=True, exist_ok=True)
        return _exif_rotated(folder / "odd.jpg")
    name, mode, save = {
        "cmyk-jpg": ("odd.jpg", "CMYK", {}),
        "grey-png": ("odd.png", "L", {}),
        "rgba-png": ("odd.png", "RGBA", {}),
        "grey-alpha-png": ("odd.png", "LA", {}),
        "palette-png": ("odd.png", "P", {}),
        "16-bit-png": ("odd.png", "I;16", {}),
        "progressive-jpg": ("odd.jpg", "RGB", {"progressive": True}),
        "tiff": ("odd.tif", "RGB", {}),
        "webp": ("odd.webp", "RGB", {"lossless": True}),
        "upper-case": ("ODD.JPG", "RGB", {}),
        "jpeg-suffix": ("odd.jpeg", "RGB", {}),
        "16-bit-tiff": ("odd.tiff", "I;16", {}),
    }[kind]
    return photo(folder, name, mode=mode, **save)


def dome_model(folder: Path) -> Path:
    """An untrained tiny dome SNet's model file (no canvases): relief-eval's cases about the
    shards run with it, so that the shipped model's need for relief-canvas's files does
    not answer for them."""
    from dataclasses import asdict

    from relief.model import save_model
    from relief.networks import build_network
    from train.losses import LossParams

    weights, _ = save_model(folder / "dome" / "snet-l2", build_network("tiny-dome"), "tiny-dome",
                            {"stage": "snet-l2", "style": "l2", "loss": "l2", "trained_resolution": 32,
                             "loss_params": asdict(LossParams())})
    return weights


def canvased_shards(folder: Path) -> Path:
    """:func:`shards` with relief-canvas's files beside them (the real detectors)."""
    data = shards(folder)
    subprocess.run([str(Path(sys.executable).with_name("relief-canvas")), str(data), "--quiet"], check=True,
                   capture_output=True)
    return data


def corrupt_model(folder: Path, kind: str, style="l2") -> Path:
    """A copy of a shipped model damaged in the way ``kind`` says; returns its .safetensors."""
    from relief.model import style_path

    source = style_path(style)
    folder.mkdir(parents=True, exist_ok=True)
    weights, meta = folder / "m.safetensors", folder / "m.json"
    shutil.copy(source, weights)
    shutil.copy(source.with_suffix(".json"), meta)
    data = bytearray(weights.read_bytes())
    if kind == "truncated":
        weights.write_bytes(bytes(data[: len(data) // 2]))
    elif kind == "zero-bytes":
        weights.write_bytes(b"")
    elif kind == "flipped-header":
        weights.write_bytes(bytes(data[:8] + b"{" * 4 + data[12:]))
    elif kind == "huge-header-length":
        weights.write_bytes(struct.pack("<Q", 2 ** 62) + bytes(data[8:]))
    elif kind == "flipped-weights":
        data[-100] ^= 0xFF
        weights.write_bytes(bytes(data))
    elif kind == "no-json":
        meta.unlink()
    elif kind == "garbage-json":
        meta.write_text("{ not json")
    elif kind == "foreign-json":
        meta.write_text(json.dumps({"hello": "world"}))
    elif kind == "pickle-named-safetensors":
        import pickle

        weights.write_bytes(pickle.dumps({"weight": [1, 2, 3]}))
    elif kind == "other-network":  # a DNet file given as SNet (or the other way round)
        dnet = style_path("l2").parent / "dnet.safetensors"
        shutil.copy(dnet, weights)
        shutil.copy(dnet.with_suffix(".json"), meta)
    else:
        raise ValueError(kind)
    return weights


def height_map(folder: Path, kind: str) -> Path:
    """A height-map input for relief-from-depth, named ``map.*``."""
    folder.mkdir(parents=True, exist_ok=True)
    v, u = np.mgrid[0:64, 0:48]
    dome = np.clip(1 - ((u - 24) / 16.0) ** 2 - ((v - 32) / 24.0) ** 2, 0, None).astype(np.float32) * 5
    if kind == "good-exr":
        shutil.copy(BUST, folder / "map.exr")
        return folder / "map.exr"
    if kind in ("truncated-exr", "zero-bytes-exr", "text-exr", "flipped-exr"):
        path = folder / "map.exr"
        data = BUST.read_bytes()
        path.write_bytes({"truncated-exr": data[:400], "zero-bytes-exr": b"", "text-exr": b"hello\n",
                          "flipped-exr": data[:4] + bytes(200) + data[204:]}[kind])
        return path
    path = folder / "map.npy"
    if kind == "good-npy":
        np.save(path, dome)
    elif kind == "int-npy":
        np.save(path, (dome * 100).astype(np.int16))
    elif kind == "float64-npy":
        np.save(path, dome.astype(np.float64))
    elif kind == "fortran-npy":
        np.save(path, np.asfortranarray(dome))
    elif kind == "channel-npy":
        np.save(path, dome[..., None])
    elif kind == "complex-npy":
        np.save(path, dome.astype(np.complex64))
    elif kind == "object-npy":
        np.save(path, np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
    elif kind == "rgb-npy":
        np.save(path, np.stack([dome, dome * 0.5, dome * 0.1], axis=-1))
    elif kind == "bool-npy":
        np.save(path, dome > 1)
    elif kind == "1d-npy":
        np.save(path, dome.ravel())
    elif kind == "tiny-npy":
        np.save(path, np.ones((1, 1), np.float32))
    elif kind == "nan-npy":
        np.save(path, np.full((64, 48), np.nan, np.float32))
    elif kind == "inf-npy":
        np.save(path, np.where(dome > 0, np.inf, 0).astype(np.float32))
    elif kind == "some-nan-npy":
        holes = dome.copy()
        holes[:5] = np.nan
        np.save(path, holes)
    elif kind == "flat-npy":
        np.save(path, np.full((64, 48), 3.0, np.float32))
    elif kind == "truncated-npy":
        np.save(path, dome)
        path.write_bytes(path.read_bytes()[:150])
    elif kind == "zero-bytes-npy":
        path.write_bytes(b"")
    elif kind == "text-npy":
        path.write_text("1 2 3\n4 5 6\n")
    elif kind == "huge-shape-npy":  # the header claims 10^5 x 10^5 floats
        header = "{'descr': '<f4', 'fortran_order': False, 'shape': (100000, 100000), }"
        header += " " * (118 - len(header)) + "\n"
        path.write_bytes(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + bytes(64))
    elif kind in ("png8", "png16", "tiff-float"):
        scaled = dome / dome.max()
        path = folder / ("map.tif" if kind == "tiff-float" else "map.png")
        image = {"png8": lambda: Image.fromarray((scaled * 255).astype(np.uint8)),
                 "png16": lambda: Image.fromarray((scaled * 65535).astype(np.uint16)),
                 "tiff-float": lambda: Image.fromarray(dome, mode="F")}[kind]()
        image.save(path)
    elif kind == "rgb-png":
        path = folder / "map.png"
        Image.fromarray(np.repeat(((dome / dome.max()) * 255).astype(np.uint8)[..., None], 3, axis=-1)).save(path)
    elif kind == "bomb-png":
        path = _bomb_png(folder / "map.png")
    elif kind == "folder-exr":
        path = folder / "map.exr"
        path.mkdir()
    elif kind == "dangling-link":
        path = folder / "map.exr"
        path.symlink_to(folder / "nowhere.exr")
    elif kind == "missing":
        path = folder / "map.exr"
    elif kind == "gif":
        path = folder / "map.gif"
        Image.fromarray((dome * 40).astype(np.uint8)).save(path)
    else:
        raise ValueError(kind)
    return path


def shards(folder: Path, kind: str = "good") -> Path:
    """A tiny shard folder (2 scenes of 2 views), damaged in the way ``kind`` says."""
    from synthetic_shards import make_training_shards

    data = make_training_shards(folder / "data", scenes=2, views=2, size=32)
    tars = sorted(data.glob("*.tar"))
    if kind == "good":
        return data
    if kind == "empty":
        for path in data.iterdir():
            path.unlink()
    elif kind == "garbage-tar":
        tars[0].write_bytes(b"not a tar at all" * 100)
    elif kind == "truncated-tar":
        tars[0].write_bytes(tars[0].read_bytes()[:700])
    elif kind == "no-index":
        for index in data.glob("*.index.json"):
            index.unlink()
    elif kind == "garbage-index":
        for index in data.glob("*.index.json"):
            index.write_text("{ nope")
    elif kind == "format-only-index":
        for index in data.glob("*.index.json"):
            meta = json.loads(index.read_text())
            index.write_text(json.dumps({key: meta[key] for key in ("format", "version") if key in meta}))
    elif kind in ("bomb-member", "flipped-tar-header"):
        members = []
        bomb = bomb_png_bytes()
        with tarfile.open(tars[0]) as tar:
            for info in tar:
                payload = tar.extractfile(info).read()
                if kind == "bomb-member" and info.name.endswith("mask.png"):
                    payload = bomb
                members.append((info, payload))
        with tarfile.open(tars[0], "w", format=tarfile.USTAR_FORMAT) as tar:
            for info, payload in members:
                info.size = len(payload)
                tar.addfile(info, io.BytesIO(payload))
        if kind == "flipped-tar-header":
            data_bytes = bytearray(tars[0].read_bytes())
            data_bytes[5] ^= 0x20  # the first member's name changes
            tars[0].write_bytes(bytes(data_bytes))
    else:
        raise ValueError(kind)
    return data


def _file(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    blocker = folder / "a-file"
    blocker.write_text("x")
    return blocker


# ---------------------------------------------------------------- the cases


def _predict(*flags, source="photo", expect=USAGE, needle="", outputs=()):
    def build(folder):
        src = photo(folder / "in", "good.png")
        return [src, "--out", folder / "out", *[f(folder) if callable(f) else f for f in flags]]
    return build


def _export_flag_cases() -> list[tuple[list, str]]:
    """Export options shared by relief-predict and relief-from-depth, and the option named."""
    values = {
        "--size-mm": ["0", "-10", "inf", "nan", "abc", "1e9"], "--width-mm": ["0", "-1", "inf", "nan"],
        "--depth-mm": ["0", "-1", "inf", "nan", "abc", "1e7"], "--base-mm": ["-1", "inf", "nan"],
        "--max-triangles": ["-1", "10", "999", "abc", "1.5"], "--mesh-method": ["bogus"],
        "--formats": ["bogus", "", ",", "stl,gif"], "--polarity": ["sideways"],
        "--light-azimuth": ["nan", "inf", "abc"], "--light-elevation": ["0", "95", "-5", "nan"],
    }
    cases = [([option, value], option) for option, options in values.items() for value in options]
    cases.append((["--size-mm", "100", "--width-mm", "80"], "--width-mm"))
    return cases


def all_cases() -> list[Case]:
    cases: list[Case] = []
    add = cases.append

    # relief-predict: photos (and sidecar masks) that cannot be used, alone and beside a good photo.
    def alone_and_in_batch(what, make, kinds, needle):
        for kind in kinds:
            def alone(folder, kind=kind):
                return [make(folder / "in", kind), "--out", folder / "out", "--formats", "exr"]

            def batch(folder, kind=kind):
                good = photo(folder / "in", "good.png")
                return [make(folder / "in", kind), good, "--out", folder / "out", "--formats", "exr"]
            add(Case(f"predict-{what}-{kind}", "relief-predict", alone, INPUT, needle))
            add(Case(f"predict-{what}-{kind}-in-batch", "relief-predict", batch, BATCH, needle))

    alone_and_in_batch(
        "photo",
        bad_photo,
        (
            "truncated-jpg",
            "truncated-png",
            "zero-bytes",
            "text",
            "html-as-png",
            "bomb",
            "folder",
            "dangling-link",
            "link-loop",
            "missing",
            "tiny",
            "one-pixel",
            "sliver",
            "flipped-bytes",
            "no-person",
        ),
        "bad.",
    )
    alone_and_in_batch("mask", bad_mask, ("wrong-size", "empty", "one-pixel", "text", "truncated", "bomb", "folder"),
                       "bad.mask.png")
    for kind in ("cmyk-jpg", "grey-png", "rgba-png", "grey-alpha-png", "palette-png", "16-bit-png", "progressive-jpg",
                 "tiff", "webp", "upper-case", "jpeg-suffix", "16-bit-tiff", "exif-rotated"):
        def odd(folder, kind=kind):
            return [odd_good_photo(folder / "in", kind), "--out", folder / "out", "--formats", "exr,png,stl"]
        add(Case(f"predict-good-{kind}", "relief-predict", odd, OK, outputs=("*.relief.exr", "*.stl", "*.json")))

    def whole_mask(folder):
        path = photo(folder / "in", "bad.png", mask=False)
        Image.new("L", (96, 128), 255).save(folder / "in" / "bad.mask.png")
        return [path, "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-mask-whole-photo", "relief-predict", whole_mask, EITHER, "bad.mask.png"))

    def mask_rgb(folder):
        path = photo(folder / "in", "good.png", mask=False)
        _, person = _person()
        Image.fromarray((person * 255).astype(np.uint8)).convert("RGB").save(folder / "in" / "good.mask.png")
        return [path, "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-mask-rgb", "relief-predict", mask_rgb, OK, outputs=("good.json",)))

    def mask_01(folder):
        path = photo(folder / "in", "good.png", mask=False)
        _, person = _person()
        Image.fromarray(person.astype(np.uint8)).save(folder / "in" / "good.mask.png")
        return [path, "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-mask-values-0-and-1", "relief-predict", mask_01, OK, outputs=("good.json",)))

    # relief-predict: export options and its own options, each refused before any work.
    for flags, option in _export_flag_cases():
        add(Case(f"predict-flag{' '.join(flags) or 'empty'}", "relief-predict", _predict(*flags), USAGE, option))
    for flags, option in [
        (["--structure-size", "0"], "--structure-size"),
        (["--structure-size", "-5"], "--structure-size"),
        (["--structure-size", "abc"], "--structure-size"),
        (["--structure-size", "100000"], "--structure-size"),
        (["--detail-weight", "nan"], "--detail-weight"),
        (["--detail-weight", "-1"], "--detail-weight"),
        (["--detail-weight", "inf"], "--detail-weight"),
        (["--style", "bogus"], "--style"),
        (["--model", "missing.safetensors"], "--model"),
        (["--model", lambda f: f], "--model"),
        (["--detail-model", "missing.safetensors"], "--detail-model"),
        (["--detail-model", lambda f: f], "--detail-model"),
        (["--mask-dir", "no-such-folder"], "--mask-dir"),
        (["--mask-dir", _file], "--mask-dir"),
        (["--device", "bogus"], "--device"),
        (["--device", "cuda"], "--device"),
        (["--out", lambda f: _file(f) / "out"], "--out"),
        (["--out", ""], "--out"),
        (["--bogus-option"], "--bogus-option"),
    ]:
        if flags == ["--device", "cuda"] and _has_cuda():
            continue
        add(Case(f"predict-flag{' '.join(str(x) for x in flags if not callable(x))}-{len(cases)}", "relief-predict",
                 _predict(*flags), USAGE, option))

    def no_inputs(folder):
        return ["--out", folder / "out"]
    add(Case("predict-no-inputs", "relief-predict", no_inputs, USAGE, "INPUTS"))

    def empty_folder(folder):
        (folder / "in").mkdir(parents=True)
        return [folder / "in", "--out", folder / "out"]
    add(Case("predict-empty-folder", "relief-predict", empty_folder, INPUT, "in"))

    def same_stem(folder):
        photo(folder / "in", "bad.jpg")
        photo(folder / "in", "bad.png")
        photo(folder / "in", "good.png")
        return [folder / "in", "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-same-stem", "relief-predict", same_stem, BATCH, "bad.png"))

    def out_is_input(folder):
        photo(folder / "in", "good.png")
        return [folder / "in", "--out", folder / "in", "--formats", "exr,png,preview"]
    add(Case("predict-out-is-input", "relief-predict", out_is_input, OK, outputs=("good.json", "contact-sheet.png")))

    def out_is_input_twice(folder):
        photo(folder / "in", "good.png")
        _invoke("relief-predict", [folder / "in", "--out", folder / "in", "--formats", "exr,png,preview"])
        return [folder / "in", "--out", folder / "in", "--formats", "exr,png,preview"]
    add(Case("predict-out-is-input-second-run", "relief-predict", out_is_input_twice, OK, outputs=("good.json",)))

    def stale_partial(folder):
        photo(folder / "in", "good.png")
        (folder / "out").mkdir(parents=True)
        (folder / "out" / ".good.stl.partial-999999999").write_bytes(b"half")
        return [folder / "in", "--out", folder / "out", "--formats", "stl"]
    add(Case("predict-stale-partial-removed", "relief-predict", stale_partial, OK, outputs=("good.stl",)))

    for kind in ("truncated", "zero-bytes", "flipped-header", "huge-header-length", "flipped-weights", "no-json",
                 "garbage-json", "foreign-json", "pickle-named-safetensors", "other-network"):
        for option in ("--model", "--detail-model"):
            def model_case(folder, kind=kind, option=option):
                style = "dnet" if option == "--detail-model" else "l2"
                weights = (
                    corrupt_model(folder / "m", kind, style="l2")
                    if style == "l2"
                    else _corrupt_dnet(folder / "m", kind)
                )
                return [photo(folder / "in", "good.png"), "--out", folder / "out", option, weights]
            add(Case(f"predict{option}-{kind}", "relief-predict", model_case, INPUT, "m."))

    # relief-from-depth: maps and the same export options.
    for kind in ("truncated-exr", "zero-bytes-exr", "text-exr", "flipped-exr", "complex-npy", "object-npy", "rgb-npy",
                 "1d-npy", "tiny-npy", "nan-npy", "inf-npy", "truncated-npy", "zero-bytes-npy", "text-npy",
                 "huge-shape-npy", "bomb-png", "folder-exr", "dangling-link", "missing", "gif", "bool-npy", "flat-npy"):
        def map_alone(folder, kind=kind):
            return [height_map(folder / "in", kind), "--out", folder / "out", "--formats", "exr"]

        def map_batch(folder, kind=kind):
            good = height_map(folder / "good", "good-npy")
            good = good.rename(folder / "good" / "good.npy")
            return [height_map(folder / "in", kind), good, "--out", folder / "out", "--formats", "exr"]
        expect = EITHER if kind in ("bool-npy", "flat-npy") else INPUT
        add(Case(f"from-depth-map-{kind}", "relief-from-depth", map_alone, expect, "map."))
        if expect == INPUT:
            add(Case(f"from-depth-map-{kind}-in-batch", "relief-from-depth", map_batch, BATCH, "map."))
    for kind in ("good-exr", "good-npy", "int-npy", "float64-npy", "fortran-npy", "channel-npy", "some-nan-npy", "png8",
                 "png16", "tiff-float", "rgb-png"):
        def good_map(folder, kind=kind):
            return [height_map(folder / "in", kind), "--out", folder / "out", "--formats", "exr,stl"]
        add(Case(f"from-depth-good-{kind}", "relief-from-depth", good_map, OK, outputs=("map.relief.exr", "map.stl")))

    def from_depth(*flags):
        def build(folder):
            return [height_map(folder / "in", "good-npy"), "--out", folder / "out",
                    *[f(folder) if callable(f) else f for f in flags]]
        return build
    for flags, option in _export_flag_cases() + [
        (["--pixel-size", "0"], "--pixel-size"),
        (["--pixel-size", "inf"], "--pixel-size"),
        (["--pixel-size", "nan"], "--pixel-size"),
        (["--pixel-size", "-1"], "--pixel-size"),
        (["--alpha", "-1"], "--alpha"),
        (["--alpha", "nan"], "--alpha"),
        (["--out", lambda f: _file(f) / "out"], "--out"),
    ]:
        add(
            Case(
                f"from-depth-flag{' '.join(str(x) for x in flags if not callable(x))}-{len(cases)}",
                "relief-from-depth",
                from_depth(*flags),
                USAGE,
                option,
            )
        )

    def depth_same_stem(folder):
        height_map(folder / "in", "good-npy")
        shutil.copy(BUST, folder / "in" / "map.exr")
        good = height_map(folder / "good", "good-npy").rename(folder / "good" / "good.npy")
        return [folder / "in" / "map.exr", folder / "in" / "map.npy", good, "--out", folder / "out", "--formats", "exr"]
    add(Case("from-depth-same-stem", "relief-from-depth", depth_same_stem, BATCH, "map.npy"))

    def depth_bad_mask(kind):
        def build(folder):
            path = height_map(folder / "in", "good-npy")
            write_bad_mask(folder / "in" / "map.mask.png", kind, (64, 48))
            return [path, "--out", folder / "out", "--formats", "exr"]
        return build
    for kind in ("wrong-size", "empty", "one-pixel", "text", "truncated", "bomb", "folder"):
        add(Case(f"from-depth-mask-{kind}", "relief-from-depth", depth_bad_mask(kind), INPUT, "map.mask.png"))

    # relief-eval
    for kind, expect, needle in [
        ("empty", INPUT, "data"),
        ("garbage-tar", INPUT, ".tar"),
        ("truncated-tar", INPUT, ".tar"),
        ("no-index", INPUT, "data"),
        ("garbage-index", INPUT, "index.json"),
        ("bomb-member", INPUT, ".tar"),
        ("flipped-tar-header", INPUT, ".tar"),
    ]:
        def eval_case(folder, kind=kind):
            return [shards(folder, kind), "--out", folder / "eval", "--quiet", "--model", dome_model(folder)]
        add(Case(f"eval-shards-{kind}", "relief-eval", eval_case, expect, needle))

    def eval_good(folder):
        return [shards(folder), "--out", folder / "eval", "--quiet", "--limit", "4", "--model", dome_model(folder)]
    add(Case("eval-good", "relief-eval", eval_good, OK, outputs=("eval.json",)))

    # The shipped model takes canvases: with relief-canvas's files it scores, without them
    # it names the command that makes them.
    def eval_good_canvases(folder):
        return [canvased_shards(folder), "--out", folder / "eval", "--quiet", "--limit", "4"]
    add(Case("eval-good-canvases", "relief-eval", eval_good_canvases, OK, outputs=("eval.json",)))

    def eval_no_canvases(folder):
        return [shards(folder), "--out", folder / "eval", "--quiet", "--limit", "4"]
    add(Case("eval-no-canvases", "relief-eval", eval_no_canvases, INPUT, "run relief-canvas"))

    # --body-volume reads the body canvas whatever the model: a dome model needs the files too.
    def eval_body_volume(folder, canvased=True):
        data = canvased_shards(folder) if canvased else shards(folder)
        return [data, "--out", folder / "eval", "--quiet", "--limit", "4", "--model", dome_model(folder),
                "--body-volume", "0.5"]
    add(Case("eval-body-volume", "relief-eval", eval_body_volume, OK, outputs=("eval.json",)))
    add(Case("eval-body-volume-no-canvases", "relief-eval", lambda folder: eval_body_volume(folder, False), INPUT,
             "--body-volume reads the body canvas"))

    def eval_flags(*flags):
        def build(folder):
            return [shards(folder), "--out", folder / "eval", *[f(folder) if callable(f) else f for f in flags]]
        return build

    for flags, option in [
        (["--limit", "0"], "--limit"),
        (["--limit", "-3"], "--limit"),
        (["--body-volume", "2"], "--body-volume"),
        (["--style", "bogus"], "--style"),
        (["--model", "missing.safetensors"], "--model"),
        (["--device", "bogus"], "--device"),
        (["--out", lambda f: _file(f) / "eval"], "--out"),
    ] + ([] if _has_cuda() else [(["--device", "cuda"], "--device")]):
        add(Case(f"eval-flag{' '.join(str(x) for x in flags if not callable(x))}", "relief-eval", eval_flags(*flags),
                 USAGE, option))
    for kind in ("truncated", "zero-bytes", "flipped-header", "flipped-weights", "no-json", "other-network"):
        def eval_model(folder, kind=kind):
            return [shards(folder), "--out", folder / "eval", "--quiet", "--model", corrupt_model(folder / "m", kind)]
        add(Case(f"eval-model-{kind}", "relief-eval", eval_model, INPUT, "m."))

    def eval_missing(folder):
        return [folder / "nowhere", "--out", folder / "eval"]
    add(Case("eval-missing-data", "relief-eval", eval_missing, USAGE, "nowhere"))

    # relief-train
    def train(*flags, kind="good"):
        def build(folder):
            return [shards(folder, kind), "--out", folder / "run", "--quiet", "--workers", "0",
                    *[f(folder) if callable(f) else f for f in flags]]
        return build

    for flags, option in [
        (["--batch-size", "0"], "--batch-size"),
        (["--crop", "0"], "--crop"),
        (["--crop", "8"], "--crop"),
        (["--lr", "0"], "--lr"),
        (["--lr", "-1"], "--lr"),
        (["--lr", "nan"], "--lr"),
        (["--alpha1", "3", "--alpha2", "2"], "--alpha1"),
        (["--epochs", "x"], "--epochs"),
        (["--epochs", "snet-l2=-1"], "--epochs"),
        (["--epochs", "nosuch=3"], "nosuch"),
        (["--stages", "bogus"], "bogus"),
        (["--snet", "bogus"], "bogus"),
        (["--dnet", "bogus"], "bogus"),
        (["--workers", "-1"], "--workers"),
        (["--val-every", "-1"], "--val-every"),
        (["--patience", "0"], "--patience"),
        (["--max-steps", "0"], "--max-steps"),
        (["--eta", "0"], "--eta"),
        (["--alpha", "0"], "--alpha"),
        (["--seed", "abc"], "--seed"),
        (["--out", lambda f: _file(f) / "run"], "--out"),
        (["--device", "bogus"], "--device"),
    ] + ([] if _has_cuda() else [(["--device", "cuda"], "--device")]):
        add(Case(f"train-flag{' '.join(str(x) for x in flags if not callable(x))}", "relief-train", train(*flags),
                 USAGE, option))
    for kind in ("empty", "garbage-tar", "no-index", "garbage-index"):
        add(Case(f"train-shards-{kind}", "relief-train", train("--max-steps", "1", kind=kind), INPUT, "data"))

    def train_missing(folder):
        return [folder / "nowhere", "--out", folder / "run"]
    add(Case("train-missing-data", "relief-train", train_missing, USAGE, "nowhere"))

    def train_resume_other(folder):
        args = [shards(folder), "--out", folder / "run", "--quiet", "--workers", "0", "--max-steps", "1",
                "--stages", "snet-l2", "--epochs", "1", "--crop", "32", "--batch-size", "2"]
        _invoke("relief-train", args)
        return [*args[:-2], "--batch-size", "3", "--resume"]
    add(Case("train-resume-with-other-options", "relief-train", train_resume_other, INPUT, "batch_size"))

    # datagen
    def datagen(*flags):
        def build(folder):
            return ["build", "--out", folder / "ds", "--quiet", *[f(folder) if callable(f) else f for f in flags]]
        return build

    for flags, option in [
        (["--scenes", "0"], "--scenes"),
        (["--scenes", "-1"], "--scenes"),
        (["--scenes", "abc"], "--scenes"),
        (["--scenes", "1", "--views", "0"], "--views"),
        (["--scenes", "1", "--photos-per-view", "0"], "--photos-per-view"),
        (["--scenes", "1", "--samples", "0"], "--samples"),
        (["--scenes", "1", "--resolution", "8"], "--resolution"),
        (["--scenes", "1", "--resolution", "9000"], "--resolution"),
        (["--scenes", "1", "--recipe", "no-such-recipe"], "no-such-recipe"),
        (["--scenes", "1", "--recipe", lambda f: _toml(f, "[[[ not toml")], "recipe.toml"),
        (
            [
                "--scenes",
                "1",
                "--recipe",
                lambda f: _toml(
                    f, _default_recipe().replace("count_weights = { 1 = 0.40,", "count_weights = { 1 = -0.40,")
                ),
            ],
            "count_weights",
        ),
        (["--scenes", "1", "--recipe", lambda f: _toml(f, "[nonsense]\nx = 1\n")], "nonsense"),
        (["--scenes", "4", "--shard-index", "2", "--shard-count", "2"], "--shard-index"),
        (["--scenes", "4", "--shard-count", "0"], "--shard-count"),
        (["--scenes", "4", "--shard-index", "-1"], "--shard-index"),
        (["--scenes", "1", "--split", "bogus"], "--split"),
        (["--scenes", "1", "--out", lambda f: _file(f) / "ds"], "--out"),
        (["--scenes"], "--scenes"),
    ]:
        add(
            Case(
                f"datagen-build{' '.join(str(x) for x in flags if not callable(x))}-{len(cases)}",
                "datagen",
                datagen(*flags),
                USAGE,
                option,
            )
        )
    for kind, expect in [("empty", INPUT), ("garbage-tar", INPUT), ("truncated-tar", INPUT), ("no-index", INPUT),
                         ("garbage-index", INPUT), ("format-only-index", INPUT), ("flipped-tar-header", INPUT)]:
        def verify(folder, kind=kind):
            return ["verify", shards(folder, kind)]
        add(Case(f"datagen-verify-{kind}", "datagen", verify, expect, "data"))

    def verify_good(folder):
        return ["verify", shards(folder)]
    add(Case("datagen-verify-good", "datagen", verify_good, OK))
    for kind in ("empty", "garbage-tar", "truncated-tar", "bomb-member", "garbage-index"):
        def preview(folder, kind=kind):
            return ["preview", shards(folder, kind), "--out", folder / "sheet"]
        add(Case(f"datagen-preview-{kind}", "datagen", preview, INPUT, "data"))
    for flags, option in [(["--rows", "0"], "--rows"), (["--every", "0"], "--every"), (["--random", "-1"], "--random"),
                          (["--out", lambda f: _file(f) / "sheet"], "--out")]:
        def preview_flag(folder, flags=flags):
            return ["preview", shards(folder), *[f(folder) if callable(f) else f for f in flags]]
        add(Case(f"datagen-preview{' '.join(str(x) for x in flags if not callable(x))}", "datagen", preview_flag, USAGE,
                 option))

    def preview_good(folder):
        return ["preview", shards(folder), "--out", folder / "sheet", "--random", "4"]
    add(Case("datagen-preview-good", "datagen", preview_good, OK))

    def missing_root(sub):
        def build(folder):
            return [sub, folder / "nowhere"]
        return build
    for sub in ("verify", "preview"):
        add(Case(f"datagen-{sub}-missing", "datagen", missing_root(sub), USAGE, "nowhere"))
    cases += issue22_cases()
    return cases


def _default_recipe() -> str:
    return (ROOT / "blender_scenes" / "default.toml").read_text()


def _toml(folder: Path, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "recipe.toml"
    path.write_text(text)
    return path


def _corrupt_dnet(folder: Path, kind: str) -> Path:
    from relief.model import style_path

    weights = corrupt_model(folder, kind)  # damage an SNet copy, then put DNet's bytes under the same damage
    dnet = style_path("l2").parent / "dnet.safetensors"
    if kind in ("no-json", "garbage-json", "foreign-json", "other-network"):
        if kind == "other-network":
            shutil.copy(style_path("l2"), weights)
            shutil.copy(style_path("l2").with_suffix(".json"), weights.with_suffix(".json"))
        else:
            shutil.copy(dnet, weights)
        return weights
    shutil.copy(dnet.with_suffix(".json"), weights.with_suffix(".json"))
    data = bytearray(dnet.read_bytes())
    damaged = {"truncated": lambda: data[: len(data) // 2], "zero-bytes": lambda: b"",
               "flipped-header": lambda: data[:8] + b"{" * 4 + data[12:],
               "huge-header-length": lambda: struct.pack("<Q", 2 ** 62) + data[8:],
               "flipped-weights": lambda: data[:-100] + bytes([data[-100] ^ 0xFF]) + data[-99:],
               "pickle-named-safetensors": lambda: weights.read_bytes()}[kind]()
    weights.write_bytes(bytes(damaged))
    return weights


def _has_cuda() -> bool:
    try:
        import torch
    except ImportError:
        return False
    return torch.cuda.is_available()


# ---------------------------------------------------------------- running and judging


def _entry(command: str):
    if command == "relief-predict":
        from relief.cli.predict import main
    elif command == "relief-from-depth":
        from relief.cli.from_depth import main
    elif command == "relief-eval":
        from relief.cli.evaluate import main
    elif command == "relief-train":
        from train.cli import main
    elif command == "relief-soup":
        from train.soup import main
    else:
        from datagen.cli import main
    return main


def _json(folder: Path, name: str) -> dict:
    found = list(folder.rglob(name))
    return json.loads(found[0].read_text()) if found else {}


def _rgba_photo(folder: Path, name: str, alpha: np.ndarray) -> Path:
    rgb, _ = _person()
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.dstack([rgb, alpha.astype(np.uint8)])).save(folder / name)
    return folder / name


def issue22_cases() -> list[Case]:
    """Outputs in the photos' folder, masks taken wrongly, odd files: what a careless user does."""
    cases: list[Case] = []
    add = cases.append
    _, person = _person()

    # A run deletes only what it wrote: a failed x.jpg beside the user's x.relief.jpg.
    def failed_beside_lookalike(folder):
        src = folder / "in"
        photo(src, "x.relief.jpg")
        (src / "x.jpg").write_bytes(b"not a photo")
        return [src / "x.jpg", "--out", src, "--formats", "exr"]
    add(Case("predict-out-in-photos-folder-failed-keeps-lookalike", "relief-predict", failed_beside_lookalike, INPUT,
             "x.jpg", kept=("in/x.relief.jpg", "in/x.relief.mask.png")))

    # A wrong-size sidecar is refused; it and the user's own portrait.json stay.
    def wrong_size_sidecar(folder):
        src = folder / "in"
        path = photo(src, "portrait.png", mask=False)
        Image.new("L", (50, 50), 255).save(src / "portrait.mask.png")
        (src / "portrait.json").write_text('{"mine": true}')
        return [path, "--out", src, "--formats", "exr"]
    add(Case("predict-out-in-photos-folder-bad-sidecar-kept", "relief-predict", wrong_size_sidecar, INPUT,
             "portrait.mask.png", kept=("in/portrait.mask.png", "in/portrait.json")))

    def depth_wrong_size_sidecar(folder):
        src = folder / "in"
        src.mkdir(parents=True)
        shutil.copy(BUST, src / "portrait.exr")
        Image.new("L", (7, 7), 255).save(src / "portrait.mask.png")
        (src / "portrait.json").write_text('{"mine": true}')
        return [src / "portrait.exr", "--out", src, "--formats", "exr"]
    add(Case("depth-out-in-maps-folder-bad-sidecar-kept", "relief-from-depth", depth_wrong_size_sidecar, INPUT,
             "portrait.mask.png", kept=("in/portrait.mask.png", "in/portrait.json")))

    # A mask written with --persons is not read back as the user's by the next run.
    def persons_then_all(folder):
        src = folder / "in"
        alpha = np.zeros((128, 96), np.uint8)
        alpha[20:110, 8:40] = alpha[20:110, 56:88] = 255  # two figures cut out
        path = _rgba_photo(src, "two.png", alpha)
        first = _invoke("relief-predict", [path, "--out", src, "--formats", "exr", "--persons", "1"])
        assert first.exit_code == 0, first.output
        return [path, "--out", src, "--formats", "exr"]

    def all_persons_back(folder, seen):
        report = _json(folder, "two.json")
        if report.get("mask_source") != "alpha" or report.get("persons_kept") != [1, 2]:
            return f"the second run used {report.get('mask_source')} with persons {report.get('persons_kept')}"
        return None
    add(Case("predict-persons-mask-not-read-back", "relief-predict", persons_then_all, OK, check=all_persons_back))

    # Photos whose name is one of the run's own files.
    def named_like_sheet(folder):
        src = folder / "in"
        sheet = photo(src, "contact-sheet.png")
        return [sheet, photo(src, "good.png"), "--out", src, "--formats", "exr"]
    add(Case("predict-photo-named-contact-sheet", "relief-predict", named_like_sheet, BATCH, "contact-sheet.png",
             kept=("in/contact-sheet.png",)))

    def named_like_report(folder):
        src = folder / "in"
        return [photo(src, "relief-predict.jpg"), photo(src, "good.png"), "--out", src, "--formats", "exr"]
    add(Case("predict-photo-named-like-the-report", "relief-predict", named_like_report, BATCH, "relief-predict.jpg",
             kept=("in/relief-predict.jpg",)))

    def output_is_another_photo(folder):
        src = folder / "in"
        return [photo(src, "y.png"), photo(src, "y.relief.png"), "--out", src, "--formats", "png"]
    add(Case("predict-output-would-overwrite-another-photo", "relief-predict", output_is_another_photo, INPUT,
             "y.png", kept=("in/y.relief.png",)))

    # Alpha channels that cut out nothing, and masks drawn in alpha or inverted.
    v, u = np.mgrid[0:128, 0:96]
    rounded = np.where(np.minimum(u, 95 - u) + np.minimum(v, 127 - v) < 12, 0, 255)  # cut corners
    for kind, alpha in (("alpha-254-everywhere", np.full((128, 96), 254)), ("alpha-transparent-corners", rounded)):
        def opaque_alpha(folder, alpha=alpha):
            return [_rgba_photo(folder / "in", "bad.png", alpha), "--out", folder / "out", "--formats", "exr"]
        # Not a cut-out: the automatic masks look for persons (none in this drawing).
        add(Case(f"predict-{kind}", "relief-predict", opaque_alpha, INPUT, "no person found"))

    def alpha_sidecar(folder):
        path = photo(folder / "in", "good.png", mask=False)
        drawn = np.zeros((128, 96, 4), np.uint8)
        drawn[..., 3] = person * 255
        Image.fromarray(drawn).save(folder / "in" / "good.mask.png")
        return [path, "--out", folder / "out", "--formats", "exr"]

    def mask_is_the_alpha(folder, seen):
        used = np.asarray(Image.open(folder / "out" / "good.mask.png")) > 127
        return None if np.array_equal(used, person) else "the mask used is not the alpha drawn"
    add(Case("predict-sidecar-drawn-in-alpha", "relief-predict", alpha_sidecar, OK, check=mask_is_the_alpha))

    def inverted_sidecar(folder):
        path = photo(folder / "in", "good.png", mask=False)
        Image.fromarray(((~person) * 255).astype(np.uint8)).save(folder / "in" / "good.mask.png")
        return [path, "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-inverted-sidecar-warned", "relief-predict", inverted_sidecar, OK,
             check=lambda folder, seen: None if "warning:" in seen and "inverted" in seen else "no warning"))

    # EXR pixel sizes that are no pixel size.
    for kind, value in (("inf", float("inf")), ("zero", 0.0), ("text", "big")):
        def bad_pixel_size(folder, value=value):
            from relief.exr import read_exr, write_exr

            channels, _ = read_exr(BUST)
            (folder / "in").mkdir(parents=True)
            write_exr(folder / "in" / "bad.exr", channels, attributes={"pixel_size": value})
            return [folder / "in" / "bad.exr", "--out", folder / "out", "--formats", "exr"]
        add(Case(f"depth-pixel-size-{kind}", "relief-from-depth", bad_pixel_size, INPUT, "pixel_size"))

    # Odd files and names.
    def fifo(folder):
        (folder / "in").mkdir(parents=True)
        os.mkfifo(folder / "in" / "bad.jpg")
        return [folder / "in" / "bad.jpg", photo(folder / "in", "good.png"), "--out", folder / "out"]
    add(Case("predict-fifo-named-jpg", "relief-predict", fifo, BATCH, "bad.jpg"))

    def newline_name(folder):
        (folder / "in").mkdir(parents=True)
        bad = folder / "in" / "bad\nerror: forged.jpg"
        bad.write_bytes(b"not a photo")
        return [bad, photo(folder / "in", "good.png"), "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-newline-in-a-name", "relief-predict", newline_name, BATCH, "bad\\nerror"))

    def long_name(folder):
        return [photo(folder / "in", "p" * 236 + ".png"), "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-name-too-long-for-outputs", "relief-predict", long_name, INPUT, "too long"))

    def nan_tiff(folder):
        values = np.where(person, 0.8, 0.2).astype(np.float32)
        values[0, :10] = np.nan
        (folder / "in").mkdir(parents=True)
        Image.fromarray(values, mode="F").save(folder / "in" / "float.tif")
        Image.fromarray((person * 255).astype(np.uint8)).save(folder / "in" / "float.mask.png")
        return [folder / "in" / "float.tif", "--out", folder / "out", "--formats", "exr"]
    add(Case("predict-float-tiff-with-nan", "relief-predict", nan_tiff, OK,
             check=lambda folder, seen: "a warning was printed" if "Warning" in seen else None))

    def huge_budget(folder):
        return [photo(folder / "in", "good.png"), "--out", folder / "out", "--max-triangles", "2147483648"]
    add(Case("predict-max-triangles-2-31", "relief-predict", huge_budget, USAGE, "--max-triangles"))

    def depth_huge_budget(folder):
        return [BUST, "--out", folder / "out", "--max-triangles", "2147483648"]
    add(Case("depth-max-triangles-2-31", "relief-from-depth", depth_huge_budget, USAGE, "--max-triangles"))

    def index_without_tar(folder):
        data = shards(folder)
        tar = sorted(data.rglob("*.tar"))[0]
        tar.unlink()
        return ["verify", data]
    add(Case("datagen-verify-index-without-tar", "datagen", index_without_tar, INPUT, ".index.json"))

    def no_validation(folder):
        return [shards(folder), "--out", folder / "run", "--quiet", "--workers", "0", "--val-every", "0"]
    add(Case("train-val-every-0-without-val-data", "relief-train", no_validation, USAGE, "--val-every 0"))

    # relief-soup: model files that are not, or do not fit together.
    def soup_of(make):
        def build(folder):
            return [*make(folder), "--out", folder / "soup.safetensors"]
        return build

    def shipped(style):
        return ROOT / "relief" / "models" / "default" / f"snet-{style}.safetensors"

    def not_a_model(folder):
        bad = folder / "bad.safetensors"
        bad.write_bytes(b"not weights")
        (folder / "bad.json").write_text("{}")
        return [shipped("l2"), bad]

    def without_description(folder):
        bad = folder / "lone.safetensors"
        bad.write_bytes(shipped("l1").read_bytes())
        return [shipped("l2"), bad]

    def with_a_dnet(folder):
        return [shipped("l2"), ROOT / "relief" / "models" / "default" / "dnet.safetensors"]
    add(Case("soup-not-a-model", "relief-soup", soup_of(not_a_model), INPUT, "bad.json"))
    add(Case("soup-without-description", "relief-soup", soup_of(without_description), INPUT, "lone.json"))
    add(Case("soup-with-a-dnet", "relief-soup", soup_of(with_a_dnet), INPUT, "dnet.safetensors: a DNet"))
    add(Case("soup-of-one", "relief-soup", soup_of(lambda folder: [shipped("l2")]), USAGE, "two model files"))
    add(Case("soup-good", "relief-soup", soup_of(lambda folder: [shipped("l2"), shipped("l1")]), OK,
             outputs=("soup.safetensors", "soup.json")))
    return cases


def _invoke(command: str, args: list):
    from click.testing import CliRunner

    return CliRunner().invoke(_entry(command), [str(a) for a in args], catch_exceptions=True)


# What a refusal may print: error and warning lines, click's usage lines, a summary.
KNOWN_LINE_STARTS = ("error", "warning", "usage:", "try '")


def _is_summary(line: str) -> bool:
    return line.startswith("{") or " done, " in line or "; nothing " in line or " sound" in line


def judge(case: Case, folder: Path) -> tuple[str, str]:
    """Run ``case`` in ``folder``; returns (outcome, what the user saw)."""
    args = case.build(folder)
    owned = {path: path.read_bytes() for pattern in case.kept for path in folder.rglob(pattern) if path.is_file()}
    cwd = os.getcwd()
    os.chdir(folder)  # relative paths in the arguments resolve inside the case's folder
    try:
        result = _invoke(case.command, args)
    finally:
        os.chdir(cwd)
    seen = (result.stderr or "") + (result.stdout or "")
    escaped = result.exception is not None and not isinstance(result.exception, SystemExit)
    if escaped or "Traceback" in seen:
        return "traceback", f"{type(result.exception).__name__}: {result.exception}" if escaped else seen
    lost = [str(path.relative_to(folder)) for path, data in owned.items()
            if not path.is_file() or path.read_bytes() != data]
    if case.kept and (lost or not owned):
        return "user file lost", f"{lost or 'no file matched ' + str(case.kept)}: {seen}"
    problem = case.check(folder, seen) if case.check is not None else None
    if problem:
        return "check failed", f"{problem}: {seen}"
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.lower().startswith("error")]
    if case.command == "datagen" and args[0] == "verify":
        errors += [line for line in result.stdout.splitlines() if line.strip()]  # verify's report is its output
    stray = [line for line in lines if not line.lower().startswith(KNOWN_LINE_STARTS) and not _is_summary(line)]
    code = result.exit_code
    if case.expect == OK or (case.expect == EITHER and code == 0):
        if code != 0:
            return "good input lost", seen
        missing = [pattern for pattern in case.outputs if not list(folder.rglob(pattern))]
        return ("good input lost", f"missing {missing}: {seen}") if missing else ("clean", seen)
    if code == 0:
        return "exit 0 on bad input", seen
    wanted = 2 if case.expect == USAGE else 1
    if code != wanted:
        return "wrong exit", f"exit {code}: {seen}"
    if not errors or not any(case.needle in line for line in errors):
        return "message", seen
    if stray:
        return "message", f"lines that are neither errors nor the summary: {stray}"
    if case.expect == BATCH and not list(folder.rglob("good.json")):
        return "good input lost", seen
    return "clean", seen


def main() -> None:
    import tempfile
    from collections import Counter

    from relief.logs import third_party_quiet

    counts, defects = Counter(), []
    cases = all_cases()
    with tempfile.TemporaryDirectory() as tmp:
        for number, case in enumerate(cases):
            folder = Path(tmp) / f"case{number:03d}"
            folder.mkdir()
            try:
                with third_party_quiet(verbose=False):
                    outcome, seen = judge(case, folder)
            except Exception as error:  # the case's own set-up failed: a bug in this file
                outcome, seen = "sweep error", f"{type(error).__name__}: {error}"
            counts[outcome] += 1
            if outcome != "clean" or "--all" in sys.argv:
                defects.append(f"{case.id}: {outcome}: {seen.strip().splitlines()[-1] if seen.strip() else ''}")
            print(f"{number + 1:3d}/{len(cases)} {outcome:20s} {case.id}", file=sys.stderr, flush=True)
    print(f"{len(cases)} cases: " + ", ".join(f"{n} {k}" for k, n in counts.most_common()))
    for line in defects:
        print("  " + line)


if __name__ == "__main__":
    main()
