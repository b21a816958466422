"""Depth, height and mask maps are read from every supported format, or refused in one line."""

import numpy as np
import pytest
from PIL import Image

from relief.exr import read_exr, write_exr
from relief.io import InputError, read_height_map, read_mask, write_height_png16


@pytest.fixture
def ramp():
    return np.add.outer(np.arange(20.0), np.arange(30.0) * 0.5)


def test_exr_with_pixel_size(tmp_path, ramp):
    write_exr(tmp_path / "d.exr", {"Z": ramp.astype(np.float32)}, attributes={"pixel_size": 0.25})
    values, info = read_height_map(tmp_path / "d.exr")
    np.testing.assert_array_equal(values, ramp)
    assert info["pixel_size"] == 0.25


def test_blender_style_multichannel_exr(tmp_path, ramp):
    channels = {"ViewLayer.Depth.Z": ramp.astype(np.float32), "ViewLayer.Normal.Z": np.zeros((20, 30), np.float32)}
    write_exr(tmp_path / "b.exr", channels)
    np.testing.assert_array_equal(read_height_map(tmp_path / "b.exr")[0], ramp)


def test_png16_tiff_and_npy(tmp_path, ramp):
    levels = (ramp * 1000).astype(np.uint16)
    Image.fromarray(levels).save(tmp_path / "h.png")
    Image.fromarray(ramp.astype(np.float32)).save(tmp_path / "h.tif")
    np.save(tmp_path / "h.npy", ramp)
    png, info = read_height_map(tmp_path / "h.png")
    np.testing.assert_array_equal(png, levels)
    assert info["bit_depth"] == 16
    np.testing.assert_array_equal(read_height_map(tmp_path / "h.tif")[0], ramp)
    np.testing.assert_array_equal(read_height_map(tmp_path / "h.npy")[0], ramp)


def test_png16_writer_keeps_16_bits(tmp_path, ramp):
    write_height_png16(tmp_path / "o.png", ramp, top=ramp.max())
    back, info = read_height_map(tmp_path / "o.png")
    assert info["bit_depth"] == 16
    assert len(np.unique(back)) == len(np.unique(ramp))
    assert back.max() == 65535


@pytest.mark.parametrize(
    "name, make, message",
    [
        ("broken.exr", lambda p: p.write_bytes(b"not an exr"), "cannot be read"),
        ("broken.png", lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 20), "cannot be read"),
        ("nan.npy", lambda p: np.save(p, np.full((5, 5), np.nan)), "no finite value"),
        ("cube.npy", lambda p: np.save(p, np.zeros((4, 4, 2))), "2-D"),
        ("line.npy", lambda p: np.save(p, np.zeros((1, 9))), "at least 2x2"),
        ("text.npy", lambda p: np.save(p, np.array([["a", "b"], ["c", "d"]])), "not numbers"),
        ("pickle.npy", lambda p: np.save(p, np.array([{}, {}], dtype=object), allow_pickle=True), "cannot be read"),
        (
            "colour.png",
            lambda p: Image.fromarray(np.random.default_rng(0).integers(0, 255, (6, 6, 3), dtype=np.uint8)).save(p),
            "colour image",
        ),
        ("map.jpg", lambda p: p.write_bytes(b""), "unsupported"),
    ],
)
def test_bad_inputs_give_one_line_naming_the_file(tmp_path, name, make, message):
    path = tmp_path / name
    make(path)
    with pytest.raises(InputError) as caught:
        read_height_map(path)
    text = str(caught.value)
    assert text.startswith(str(path)) and message in text and "\n" not in text


def test_masks(tmp_path):
    mask = np.zeros((10, 12), np.uint8)
    mask[2:5, 3:7] = 255
    Image.fromarray(mask).save(tmp_path / "m.png")
    assert read_mask(tmp_path / "m.png", (10, 12)).sum() == 12
    with pytest.raises(InputError, match="12x10 but the map is 11x10"):
        read_mask(tmp_path / "m.png", (10, 11))
    Image.fromarray(np.zeros((10, 12), np.uint8)).save(tmp_path / "empty.png")
    with pytest.raises(InputError, match="empty"):
        read_mask(tmp_path / "empty.png", (10, 12))


def test_exr_dtypes_survive(tmp_path):
    channels = {"A": np.arange(6, dtype=np.float16).reshape(2, 3), "B": np.arange(6, dtype=np.uint32).reshape(2, 3)}
    write_exr(tmp_path / "x.exr", channels)
    back, _ = read_exr(tmp_path / "x.exr")
    for name, array in channels.items():
        assert back[name].dtype == array.dtype and np.array_equal(back[name], array)


def test_a_photo_read_ahead_is_the_photo_read_or_left_to_its_turn(tmp_path):
    import os

    from relief.photos import read_photo, read_small_photo

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    rotated = Image.fromarray(rgb)
    exif = rotated.getexif()
    exif[0x0112] = 6  # EXIF orientation: rotate 90 degrees clockwise to display
    rotated.save(tmp_path / "rotated.jpg", exif=exif)
    Image.fromarray(np.dstack([rgb, np.full((40, 60), 128, np.uint8)])).save(tmp_path / "alpha.png")
    Image.fromarray((rgb[..., 0].astype(np.uint16) * 257)).save(tmp_path / "deep.png")
    for name in ("rotated.jpg", "alpha.png", "deep.png"):
        ahead, in_turn = read_small_photo(tmp_path / name, 10_000), read_photo(tmp_path / name)
        assert np.array_equal(ahead.rgb, in_turn.rgb), name
        assert (ahead.alpha is None and in_turn.alpha is None) or np.array_equal(ahead.alpha, in_turn.alpha), name
    assert read_small_photo(tmp_path / "rotated.jpg", 10_000).rgb.shape == (60, 40, 3)  # upright
    Image.fromarray(rgb).save(tmp_path / "photo.tif")
    (tmp_path / "bad.png").write_bytes(b"not a png")
    os.mkfifo(tmp_path / "pipe.jpg")  # would block a read forever
    assert read_small_photo(tmp_path / "alpha.png", 2000) is None  # larger than asked
    for name in ("photo.tif", "bad.png", "pipe.jpg", "missing.jpg"):
        assert read_small_photo(tmp_path / name, 10_000) is None, name
