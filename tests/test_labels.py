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
