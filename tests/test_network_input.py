"""Training and prediction hand a network the same input for the same photo (one resampling
function per purpose, one tensor builder), and the resampling functions keep their promises."""

import numpy as np
import pytest
import torch

from relief.core.resample import detector_copy, network_inputs, photo_to_float, shrink_area
from relief.photos import read_photo
from relief.predict import Networks, predict_relief
from relief.shards import encode_sample
from train.data import make_item

from synthetic_shards import dome_sample


class Recorder(torch.nn.Module):
    """A stand-in network that keeps what it was given and predicts a flat zero."""

    def __init__(self):
        super().__init__()
        self.seen = []

    def forward(self, x):
        self.seen.append(x.clone())
        return torch.zeros((x.shape[0], 1) + tuple(x.shape[2:]))


def test_a_training_sample_and_a_prediction_of_its_photo_get_the_same_network_input(tmp_path):
    sample = dome_sample("scene-000000-view-00", np.random.default_rng(3), size=48, photos=1)
    members = {name.split(".", 1)[-1]: data for name, data in encode_sample(sample)}
    item = make_item(members, sample.key, 0, crop=48, rng=None)

    # The same photo as a user would give it: a PNG file, read by relief-predict's reader.
    from PIL import Image

    Image.fromarray(sample.photos[0]).save(tmp_path / "photo.png")
    rgb = read_photo(tmp_path / "photo.png").rgb
    recorder = Recorder()
    info = {"trained_resolution": 48}
    networks = Networks(recorder, info, None, None, "cpu", {})
    predict_relief(rgb, sample.mask > 0, networks=networks, structure_size=48, mirror=False)
    (seen,) = recorder.seen
    assert seen.shape == (1, 4, 48, 48)
    assert torch.equal(seen[0], item["input"])
    # The mirrored pass (the default): the same input and its mirror image, in one batch.
    recorder.seen.clear()
    predict_relief(rgb, sample.mask > 0, networks=networks, structure_size=48)
    (seen,) = recorder.seen
    assert seen.shape == (2, 4, 48, 48)
    assert torch.equal(seen[0], item["input"]) and torch.equal(seen[1], torch.flip(item["input"], dims=(2,)))


def test_photo_to_float_is_the_readers_scaling(tmp_path):
    from PIL import Image

    pixels = np.random.default_rng(0).integers(0, 256, (40, 36, 3), dtype=np.uint8)
    Image.fromarray(pixels).save(tmp_path / "p.png")
    assert np.array_equal(read_photo(tmp_path / "p.png").rgb, photo_to_float(pixels))
    with pytest.raises(ValueError, match="8-bit"):
        photo_to_float(pixels.astype(np.float32))


def test_network_inputs_keep_a_photo_at_its_size_and_shrink_others_within_range():
    rng = np.random.default_rng(1)
    rgb = rng.random((30, 40, 3)).astype(np.float32)
    mask = np.zeros((30, 40), bool)
    mask[5:25, 10:30] = True
    same_rgb, same_mask = network_inputs(rgb, mask, (40, 30))
    assert np.array_equal(same_rgb, rgb) and np.array_equal(same_mask, mask)
    small_rgb, small_mask = network_inputs(rgb, mask, (20, 15))
    assert small_rgb.shape == (15, 20, 3) and small_rgb.min() >= 0 and small_rgb.max() <= 1
    assert small_mask.dtype == bool and small_mask[3:12, 6:14].all() and not small_mask[:2].any()


def test_shrink_area_keeps_the_mean_and_the_detector_copy_is_8_bit():
    values = np.random.default_rng(2).random((64, 48))
    assert shrink_area(values, (12, 16)).mean() == pytest.approx(values.mean(), rel=1e-5)
    copy, factor = detector_copy(np.ones((100, 50, 3)), 40)
    assert copy.dtype == np.uint8 and copy.shape == (40, 20, 3) and factor == 0.4 and (copy == 255).all()


@pytest.mark.parametrize("channels", [None, 1, 3, 4, 6])
def test_shrink_area_weighs_every_input_pixel_by_the_area_an_output_pixel_covers(channels):
    """The exact area average: each pixel repeated by the output's size (rows and columns)
    and the copies averaged in blocks of the input's size give the same values."""
    rng = np.random.default_rng(11)
    shape = (10, 15) if channels is None else (10, 15, channels)
    values = rng.random(shape)
    out_rows, out_cols = 4, 6
    fine = np.repeat(np.repeat(values, out_rows, axis=0), out_cols, axis=1)
    blocks = fine.reshape(out_rows, 10, out_cols, 15, *shape[2:]).mean(axis=(1, 3))
    assert np.allclose(shrink_area(values, (out_cols, out_rows)), blocks, atol=1e-6)
    assert shrink_area(values, (out_cols, out_rows)).shape == blocks.shape
