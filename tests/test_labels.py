"""Instance labels: one numbering, left to right, in one pass however many regions."""

import numpy as np
import pytest

from relief.labels import MAX_INSTANCES, regions, renumber


def test_ids_count_left_to_right_by_the_centre_and_small_regions_drop():
    labels = np.zeros((4, 10), np.int64)
    labels[:, 7:9] = 5  # right
    labels[:, 0:2] = 9  # left
    labels[0, 4] = 2  # one pixel in the middle
    assert renumber(labels).tolist()[0] == [1, 1, 0, 0, 2, 0, 0, 3, 3, 0]
    kept = renumber(labels, min_share=0.1)
    assert set(np.unique(kept)) == {0, 1, 2} and kept[0, 4] == 0


def test_a_speckled_mask_of_tens_of_thousands_of_regions_is_numbered_in_one_pass():
    # A checkerboard: 32,768 regions of one pixel (a sidecar painted with a noisy brush).
    # The old numbering scanned the mask once per region (minutes); this one counts once.
    mask = (np.indices((256, 256)).sum(axis=0) % 2).astype(bool)
    ids = regions(mask)
    assert ids.dtype == np.uint8 and ids.max() == MAX_INSTANCES and (ids[~mask] == 0).all()
    # The leftmost 254 regions get their own ids; every region further right shares 255.
    first_columns = ids[:, :2][mask[:, :2]]
    assert first_columns.min() == 1 and (ids[:, -1][mask[:, -1]] == MAX_INSTANCES).all()


def test_bad_labels_are_refused():
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        renumber(np.zeros(5))
    with pytest.raises(ValueError, match="non-negative"):
        renumber(np.array([[-1, 2]]))
    assert renumber(np.zeros((0, 3))).shape == (0, 3)


def test_ids_present_are_the_ids_above_zero_np_unique_finds():
    """By OpenCV's histogram for uint8 ids (strided views too), by a count otherwise."""
    from relief.labels import ids_present

    rng = np.random.default_rng(5)
    for dtype in (np.uint8, np.int32, np.int64):
        for _ in range(20):
            labels = (rng.integers(0, 256, (37, 41)) * (rng.random((37, 41)) < rng.random())).astype(dtype)
            for view in (labels, labels[::3, 1::2], labels.T):
                assert ids_present(view) == [int(k) for k in np.unique(view) if k > 0]
    assert ids_present(np.zeros((0, 4), np.uint8)) == [] and ids_present(np.zeros((3, 3), np.uint8)) == []
    for dtype in (np.uint8, np.int64):  # no background at all: a person over the whole photo
        assert ids_present(np.ones((3, 3), dtype)) == [1]
        assert ids_present(np.array([[4, 4, 9]], dtype)) == [4, 9]


def test_few_uint8_ids_are_numbered_as_in_one_pass():
    """uint8 ids of a few persons take their own way (a comparison per id): the same ids as
    the one-pass way (int64 ids of the same values), for views, ties and dropped regions."""
    import relief.labels as labels_module

    rng = np.random.default_rng(7)
    for _ in range(40):
        labels = np.zeros((53, 61), np.uint8)
        for k in rng.choice(np.arange(1, 256), int(rng.integers(1, labels_module.FEW_IDS + 1)), replace=False):
            r, c = rng.integers(0, 50), rng.integers(0, 58)
            labels[r:r + int(rng.integers(1, 20)), c:c + int(rng.integers(1, 20))] = k
        share = float(rng.choice([0.0, 0.01, 0.05]))
        for view in (labels, labels[::2, 1::3], labels.T):
            assert np.array_equal(renumber(view, min_share=share), renumber(view.astype(np.int64), min_share=share))
    everywhere = np.full((3, 5), 6, np.uint8)  # a person over the whole photo, no background
    assert renumber(everywhere).tolist() == renumber(everywhere.astype(np.int64)).tolist() == [[1] * 5] * 3
    tie = np.zeros((2, 4), np.uint8)
    tie[0, 1], tie[1, 1], tie[0, 2] = 9, 4, 200  # ids 9 and 4 share a centre: the lower id first
    assert renumber(tie).tolist() == renumber(tie.astype(np.int64)).tolist() == [[0, 2, 3, 0], [0, 1, 0, 0]]
