"""Long photos (a group's panorama, a tall strip) searched in overlapping windows: the
windows, the joining of their persons, and a real six-person panorama found whole."""

import numpy as np
import pytest

from relief.persons import MAX_ASPECT, MAX_WINDOWS, WINDOW_ASPECT, WINDOW_STEP, join_windows, windows


@pytest.mark.parametrize("shape", [(100, 201), (100, 450), (512, 4096), (3000, 700), (37, 1000), (40000, 32)])
def test_windows_cover_a_long_photo_in_overlapping_steps(shape):
    rows, cols = shape
    boxes = windows(shape)
    along = 0 if cols >= rows else 1  # x or y of the boxes
    short, long = min(shape), max(shape)
    assert 2 <= len(boxes) <= MAX_WINDOWS
    starts = [box[along] for box in boxes]
    ends = [box[along + 2] for box in boxes]
    assert starts[0] == 0 and ends[-1] == long
    # Two short sides long, or longer where that many windows would be too many (a strip).
    length = boxes[0][along + 2] - boxes[0][along]
    assert length == round(WINDOW_ASPECT * short) or (length > WINDOW_ASPECT * short and len(boxes) == MAX_WINDOWS)
    for x0, y0, x1, y1 in boxes:
        assert (x1 - x0, y1 - y0) == ((length, short) if along == 0 else (short, length))
    assert max(np.diff(starts)) <= WINDOW_STEP * length + 1  # starts rounded to whole pixels


def test_a_photo_no_longer_than_two_short_sides_is_one_window():
    assert windows((100, int(MAX_ASPECT * 100))) == [(0, 0, 200, 100)]
    assert windows((300, 200)) == [(0, 0, 200, 300)]


def test_persons_seen_in_two_windows_are_joined_once_and_whole():
    """A photo 10 x 40 in windows 10 x 15 (join_windows takes any; working scale 2): a
    person whole in both of two windows (a pixel apart), one cut by a window's edge and
    whole in the next, and two persons touching in an overlap, each found by one window."""
    boxes = [(0, 0, 15, 10), (8, 0, 23, 10), (16, 0, 31, 10), (25, 0, 40, 10)]
    truth = np.zeros((20, 80), np.uint8)
    truth[4:18, 18:24] = 1   # x 9-12: whole in windows 1 and 2
    truth[2:20, 26:36] = 2   # x 13-18: cut by window 1's right edge, whole in window 2
    truth[2:20, 52:57] = 3   # x 26-28.5: whole in windows 3 and 4, touching person 4
    truth[2:20, 57:62] = 4   # x 28.5-31
    found = []
    for x0, _, x1, _ in boxes:
        ids = truth[:, 2 * x0:2 * x1].copy()
        if x0 == 8:
            # Window 2 sees person 1 one pixel further right: that sliver is not a person.
            ids[4:18, 2:8] = 0
            ids[4:18, 3:9] = 1
        if x0 == 16:
            ids[ids == 4] = 0  # window 3 sees person 3 only
        if x0 == 25:
            ids[ids == 3] = 0  # window 4 sees person 4 only
        found.append((ids, (ids > 0).astype(np.float32)))
    labels, probability = join_windows(found, boxes, (10, 40))
    assert labels.shape == probability.shape == (20, 80)
    for person in (1, 2, 3, 4):
        ids = np.unique(labels[truth == person])
        assert len(ids) == 1 and ids[0] > 0, (person, ids)
    assert len(np.unique(labels)) == 5 and (labels[truth == 0] == 0).all()
    assert (probability[truth > 0] == 1).all()  # the windows' maximum


def test_a_person_filling_a_whole_window_is_kept():
    """A window with no background at all (a close-up filling it): its person is joined
    like any other, not taken for the background and dropped."""
    boxes = [(0, 0, 10, 10), (8, 0, 18, 10)]
    first = np.ones((10, 10), np.uint8)  # person 1 fills window 1
    second = np.zeros((10, 10), np.uint8)
    second[:, :2] = 1  # and reaches 2 px into window 2
    labels, _ = join_windows([(first, first.astype(np.float32)), (second, second.astype(np.float32))], boxes,
                             (10, 18))
    assert (labels[:, :10] == 1).all() and (labels[:, 10:] == 0).all()


@pytest.mark.slow
def test_every_person_of_a_six_person_panorama_is_found_whole():
    """scikit-image's astronaut six times side by side (a 6:1 panorama): searched whole, each
    person was a sixth of the working copy tall and none was found."""
    import skimage.data

    from relief.persons import PersonSegmenter

    one = skimage.data.astronaut().astype(np.float32) / 255
    panorama = np.tile(one, (1, 6, 1))
    segmenter = PersonSegmenter()
    alone = segmenter.instances(one)
    ids = segmenter.instances(panorama)
    assert ids.shape == panorama.shape[:2]
    width = one.shape[1]
    assert len(np.unique(ids)) == 7
    for k in range(6):
        tile = ids[:, k * width:(k + 1) * width]
        kept = [i for i in np.unique(tile) if i and (tile == i).sum() > 0.05 * (alone > 0).sum()]
        assert len(kept) == 1, (k, kept)
        # The same outline as the astronaut searched alone.
        mine, theirs = tile == kept[0], alone > 0
        assert (mine & theirs).sum() / (mine | theirs).sum() > 0.85
    faces = segmenter.faces(panorama)
    assert len(faces) == 6
    assert sorted(int((x0 + x1) / 2 // width) for x0, _, x1, _ in faces) == list(range(6))
