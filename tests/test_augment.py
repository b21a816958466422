"""The camera augmentation of training photos: deterministic from its seed, photo only, and
each defect doing what its name says."""

import numpy as np
import pytest
import torch

from relief.shards import encode_sample
from train import augment as A
from train.data import make_item

from synthetic_shards import dome_sample


def _photo(seed=0, size=64):
    rng = np.random.default_rng(seed)
    base = np.clip(rng.uniform(0.2, 0.8, (size // 8, size // 8, 3)).repeat(8, 0).repeat(8, 1), 0, 1)
    return base.astype(np.float32)


def test_the_same_seed_gives_the_same_photo_and_another_seed_another():
    image = _photo()
    a = A.camera(image, np.random.default_rng([7, 1]))
    b = A.camera(image, np.random.default_rng([7, 1]))
    c = A.camera(image, np.random.default_rng([7, 2]))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.dtype == np.float32 and a.shape == image.shape and 0 <= a.min() and a.max() <= 1


def test_training_items_change_the_photo_only_and_repeat_from_their_seed():
    sample = dome_sample("scene-000001-view-00", np.random.default_rng(5), size=48, photos=1)
    members = {name.split(".", 1)[-1]: data for name, data in encode_sample(sample)}
    items = [make_item(members, sample.key, 0, crop=40, rng=np.random.default_rng(11), augmentation=style)
             for style in ("camera", "camera", "colour")]
    assert all(torch.equal(items[0][k], items[1][k]) for k in ("input", "height", "mask", "dome"))
    # The crop and flip are drawn before the photo's defects: the same window either way.
    assert torch.equal(items[0]["height"], items[2]["height"]) and torch.equal(items[0]["mask"], items[2]["mask"])
    assert not torch.equal(items[0]["input"][:3], items[2]["input"][:3])
    with pytest.raises(ValueError, match="camera"):
        A.augment(_photo(), np.random.default_rng(0), style="film")


def test_vignetting_darkens_the_corners_not_the_centre():
    flat = np.full((41, 61, 3), 0.8, np.float32)
    out = A.vignetting(flat, strength=0.4)
    assert out[20, 30, 0] == pytest.approx(0.8, abs=1e-3) and out[0, 0, 0] < 0.8 * 0.7


def test_sensor_noise_grows_with_the_signal():
    rng = np.random.default_rng(0)
    dark, bright = (A.sensor_noise(np.full((64, 64, 3), v, np.float32), shot=0.02, read=0.002, rng=rng)
                    for v in (0.05, 0.8))
    assert (bright ** 2.2).std() > 3 * (dark ** 2.2).std()  # in linear light


def test_chromatic_aberration_shifts_red_at_the_edges_and_keeps_the_centre():
    image = np.zeros((65, 65, 3), np.float32)
    image[:, 60:] = 1.0  # a bright band near the right edge
    out = A.chromatic_aberration(image, red=0.01, blue=0.0)
    assert np.array_equal(out[..., 2], image[..., 2]) and out[32, 32, 0] == image[32, 32, 0]
    assert not np.allclose(out[:, 55:62, 0], image[:, 55:62, 0])


def test_jpeg_sharpening_and_the_tone_curve():
    image = _photo(3)
    assert 0 < np.abs(A.jpeg(image, quality=40) - image).mean() < 0.05
    edge = np.zeros((9, 9, 3), np.float32)
    edge[:, 5:] = 0.5
    halo = A.sharpen(edge, amount=1.0, radius=1.0)
    assert halo[:, 5].max() > 0.5 and halo[:, 4].min() < 0.0  # overshoot on both sides: halos
    assert A.tone_curve(np.array([0.0, 1.0]), gamma=1.2, s_curve=0.2).tolist() == [0.0, 1.0]
