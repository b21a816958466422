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
