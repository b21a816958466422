"""The person masks' rules on hand-made persons (no model runs): a pose fitted to a part of
someone is not a person, the same body found twice is one, and a smaller pose within a
found person's reach is theirs, and so is a skewed refit on their bones; a person needs
a face on it or a detector's box to vouch for it."""

import numpy as np

from relief.persons import Person, _part_of, _within_reach, _without_parts, explained

SHAPE = (400, 400)
BONES = [(0, 11), (0, 12), (11, 12), (11, 23), (12, 24), (23, 24), (23, 25), (24, 26), (25, 27), (26, 28)]


def _standing(x: float, top: float, height: float) -> np.ndarray:
    """A (33, 2) skeleton of a person standing upright at column ``x`` (pixels): the head at
    ``top``, the ankles ``height`` below."""
    skeleton = np.zeros((33, 2))
    skeleton[:11] = (x, top + 0.05 * height)  # face landmarks
    skeleton[11], skeleton[12] = (x - 0.12 * height, top + 0.2 * height), (x + 0.12 * height, top + 0.2 * height)
    skeleton[13:23] = (x, top + 0.45 * height)  # arms along the body
    skeleton[23], skeleton[24] = (x - 0.08 * height, top + 0.5 * height), (x + 0.08 * height, top + 0.5 * height)
    skeleton[25], skeleton[26] = (x - 0.08 * height, top + 0.75 * height), (x + 0.08 * height, top + 0.75 * height)
    skeleton[27:] = (x, top + height)
    return skeleton


def _person(skeleton: np.ndarray, box, seen=None, confidence: float = 0.95) -> Person:
    """A person with this skeleton, its outline the box ``(x0, y0, x1, y1)``."""
    indices = np.arange(33) if seen is None else np.asarray(seen)
    probability = np.zeros(SHAPE, np.float32)
    x0, y0, x1, y1 = box
    probability[y0:y1, x0:x1] = 0.95
    return Person(skeleton[indices], indices, probability, confidence, skeleton)


def test_a_pose_fitted_to_someones_legs_is_a_part_of_them():
    tall = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    # A small second pose on the lower legs, its outline inside the tall person's.
    legs = _person(_standing(200, 300, 60), (185, 300, 215, 360), seen=[0, 11, 12, 23, 24])
    assert _part_of(legs, tall)
    assert not _part_of(tall, legs)
    assert _without_parts([tall, legs]) == [tall]


def test_two_persons_side_by_side_are_both_kept():
    left = _person(_standing(100, 20, 360), (40, 20, 160, 380))
    right = _person(_standing(300, 40, 340), (240, 40, 360, 380))
    assert _without_parts([left, right]) == [left, right]


def test_the_same_body_found_twice_is_kept_once_with_more_landmarks():
    whole = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    # A second find on nearly the same outline, fewer landmarks seen, all inside the first's.
    again = _person(_standing(205, 60, 300), (132, 22, 270, 380), seen=list(range(0, 25)))
    assert _without_parts([whole, again]) == [whole]
    assert _without_parts([again, whole]) == [whole]


def _on_bones_of(adult: Person, box, confidence: float) -> Person:
    """A pose whose landmarks lie on ``adult``'s hip and leg bones (their ends and middles),
    with other indices (a skewed fit), its outline the box."""
    skeleton = adult.skeleton
    points = np.array([skeleton[23], skeleton[24], (skeleton[23] + skeleton[25]) / 2, (skeleton[24] + skeleton[26]) / 2,
                       skeleton[25], skeleton[26], (skeleton[25] + skeleton[27]) / 2])
    indices = np.array([0, 11, 12, 23, 24, 25, 26])
    full = np.zeros((33, 2))
    full[indices] = points
    probability = np.zeros(SHAPE, np.float32)
    x0, y0, x1, y1 = box
    probability[y0:y1, x0:x1] = 0.95
    return Person(points, indices, probability, confidence, full)


def test_a_skewed_refit_on_someones_bones_is_theirs_unless_a_detector_boxes_it_apart():
    adult = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    # A second pose on the adult's legs, its outline inside the adult's (the adult's
    # segmentation takes in whatever stands in front of them too).
    refit = _on_bones_of(adult, (140, 190, 260, 380), confidence=0.9)
    assert _part_of(refit, adult, BONES)
    assert _without_parts([adult, refit], BONES) == [adult]
    assert not _part_of(adult, refit, BONES)
    # The same geometry is a child in front of the adult's legs when a person detector has a
    # box of the child's own size there; the adult's box does not count for the child.
    assert _without_parts([adult, refit], BONES, boxes=[(138, 185, 262, 380)]) == [adult, refit]
    assert _without_parts([adult, refit], BONES, boxes=[(128, 18, 272, 380)]) == [adult]
    # Without the pose model's bones the rule has nothing to measure.
    assert not _part_of(refit, adult)


def test_a_smaller_pose_within_reach_is_a_part_and_a_far_one_is_not():
    person = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    near = _person(_standing(215, 250, 100), (200, 250, 240, 350))
    far = _person(_standing(360, 250, 100), (340, 250, 380, 350))
    assert _within_reach(near, person, BONES)
    assert not _within_reach(far, person, BONES)


def test_a_person_needs_a_face_on_it_or_a_person_box_to_vouch_for_it():
    person = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    assert not explained(person, faces=[], bodies=[])
    assert explained(person, faces=[(185, 30, 215, 62)], bodies=[])  # a face on its head
    assert not explained(person, faces=[(5, 30, 35, 62)], bodies=[])  # a face beside it
    assert not explained(person, faces=[(198, 30, 202, 34)], bodies=[])  # a speck: not this body's face
    assert explained(person, faces=[], bodies=[(140, 30, 260, 370)])  # NanoDet's box around it
    assert not explained(person, faces=[], bodies=[(300, 30, 390, 370)])  # someone else's box
    # A table top the pose model took for a body: wide and low, nobody's face or box on it.
    table = _person(_standing(200, 250, 80), (20, 250, 380, 330))
    assert not explained(table, faces=[(185, 30, 215, 62)], bodies=[(140, 30, 260, 370)])


def test_nanodet_boxes_no_found_person_fills_are_searched_again_grown():
    from relief.persons import PersonSegmenter

    person = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    bodies = [((140, 30, 260, 370), 0.9),  # around the found person: filled
              ((300, 100, 380, 300), 0.8),  # someone beside them nobody found
              ((20, 100, 60, 200), 0.2)]  # too unsure to search
    unfilled = PersonSegmenter._unfilled_bodies(bodies, [person], SHAPE)
    assert unfilled == [(280, 80, 400, 320)]  # grown by a quarter of its width, a tenth of its height


def test_a_found_person_fills_one_body_box_the_one_it_matches_best():
    from relief.persons import EXPLAINING_BOX_IOU, PersonSegmenter, box_iou

    person = _person(_standing(200, 20, 360), (130, 20, 270, 380))
    own, beside = (140, 30, 260, 370), (200, 40, 320, 380)  # hers, and his behind her shoulder
    assert box_iou(beside, person.outline_box()) >= EXPLAINING_BOX_IOU  # her outline overlaps his box too
    unfilled = PersonSegmenter._unfilled_bodies([(own, 0.9), (beside, 0.8)], [person], SHAPE)
    assert unfilled == [(170, 6, 350, 400)]  # his, grown: nobody found fills it
    assert PersonSegmenter._unfilled_bodies([(beside, 0.8)], [person], SHAPE) == []  # alone, hers fills it


def test_a_sure_body_box_is_segmented_unless_a_found_outline_explains_it_or_its_twin():
    from relief.persons import PersonSegmenter

    # A woman above a table: NanoDet boxes her twice, above the table and whole (her legs
    # show below it); her outline fills the first, and the second is the same body.
    outline = (150, 470, 285, 610)
    upper, whole = (162, 488, 282, 604), (151, 473, 282, 758)
    assert PersonSegmenter._explained_bodies([upper, whole], [outline]) == {0, 1}
    # A man behind a woman: his box lies inside hers, but narrower; her outline fills hers.
    hers, his = (110, 60, 370, 400), (120, 80, 220, 300)
    assert PersonSegmenter._explained_bodies([hers, his], [(100, 50, 380, 400)]) == {0}


def test_a_pose_fitted_across_two_persons_side_by_side_is_not_a_third():
    left = _person(_standing(120, 40, 320), (70, 40, 170, 360))
    right = _person(_standing(230, 40, 320), (180, 40, 280, 360))
    # One pose with a shoulder and a hip on each, its outline the two of them.
    skeleton = _standing(175, 40, 320)
    skeleton[[11, 23, 25, 27]] = skeleton[[11, 23, 25, 27]] - (40, 0)
    skeleton[[12, 24, 26, 28]] = skeleton[[12, 24, 26, 28]] + (40, 0)
    across = _person(skeleton, (70, 40, 280, 360), seen=[11, 12, 23, 24, 25, 26, 27, 28])
    assert _without_parts([left, across, right]) == [left, right]
    # A person standing between two others, its landmarks on its own body: kept.
    middle = _person(_standing(175, 60, 300), (150, 60, 200, 360))
    assert _without_parts([left, middle, right]) == [left, middle, right]


def test_one_body_fitted_twice_with_a_wider_outline_is_kept_once():
    whole = _person(_standing(200, 20, 360), (130, 16, 270, 384))
    # The same body again, a little skewed, fewer landmarks seen, its outline taking in a bag
    # beside it: neither outline is nearly the other's, but each holds the other's landmarks.
    again = _person(_standing(203, 22, 356), (130, 16, 350, 384), seen=list(range(0, 25)), confidence=0.9)
    assert _without_parts([whole, again], BONES) == [whole]
    assert _without_parts([again, whole], BONES) == [whole]
    # Two persons side by side, one's outline running onto the other: both kept.
    beside = _person(_standing(300, 40, 340), (200, 40, 360, 380))
    assert _without_parts([whole, beside], BONES) == [whole, beside]


def test_the_painted_out_colour_is_numpys_median():
    from relief.persons import median_colour

    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 10, 4096):
        pixels = rng.integers(0, 256, (n, 3), dtype=np.uint8)
        pixels[: n // 2, 2] = 200  # ties across the middle
        assert np.array_equal(median_colour(pixels), np.median(pixels, axis=0))


def test_growing_a_mask_is_scipys_repeated_dilation():
    from scipy.ndimage import binary_dilation

    from relief.persons import grown

    rng = np.random.default_rng(4)
    mask = rng.random((60, 80)) > 0.97
    mask[0, :5] = mask[-1, -3:] = True  # at the borders too
    for steps in (1, 2, 6):
        assert np.array_equal(grown(mask, steps), binary_dilation(mask, iterations=steps))
