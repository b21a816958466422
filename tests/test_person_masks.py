"""Person masks on real photos and on rendered persons pasted onto real ones: only persons,
persons cut by the frame, no tile-edge rectangles, furniture in front kept out (real
mediapipe and OpenCV models)."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytestmark = pytest.mark.slow
PHOTOS = Path(__file__).resolve().parents[1] / "examples" / "photos"


@pytest.fixture(scope="module")
def segmenter():
    from relief.persons import PersonSegmenter

    return PersonSegmenter()


def _photo(name):
    return np.asarray(Image.open(PHOTOS / name).convert("RGB")).astype(np.float32) / 255


def _astronaut():
    import skimage.data

    return skimage.data.astronaut().astype(np.float32) / 255


def _longest_straight_edge(ids: np.ndarray) -> int:
    """The longest run of a person's outline along one row or column inside the photo (not
    on its border), pixels: a crop's edge cut into a person shows as a long straight run."""
    longest = 0
    for k in np.unique(ids)[1:]:
        person = ids == k
        for steps in (np.diff(person.astype(np.int8), axis=0)[1:-1], np.diff(person.astype(np.int8), axis=1)[:, 1:-1]):
            edge = steps != 0
            for line in (edge.T if steps.shape[0] < steps.shape[1] else edge):
                runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], line.astype(np.int8), [0]]))))[::2]
                longest = max(longest, int(runs.max()) if len(runs) else 0)
    return longest


def test_a_helmet_beside_the_astronaut_is_not_a_second_person(segmenter):
    ids = segmenter.instances(_astronaut())
    assert ids.max() == 1
    # The helmet (bottom right) is not hers either.
    assert (ids[430:, 380:] > 0).mean() < 0.2


@pytest.mark.parametrize("photo", ["grace_hopper.jpg", "synthetic-seed117.png", "astronaut"])
def test_no_person_has_a_tile_edge_rectangle(segmenter, photo):
    rgb = _astronaut() if photo == "astronaut" else _photo(photo)
    ids = segmenter.instances(rgb)
    assert ids.max() >= 1
    # Straight runs of an outline stay short (a shoulder or a hem is not a row of pixels).
    assert _longest_straight_edge(ids) < 0.15 * max(rgb.shape[:2])


def test_a_person_cut_by_the_frame_is_found(segmenter):
    rgb = _photo("synthetic-seed114.png")
    whole = segmenter.instances(rgb) > 0
    rows, cols = np.nonzero(whole)
    # Only the upper half of the persons shows, and the left edge cuts into them.
    bottom = int((rows.min() + rows.max()) / 2)
    left = int(cols.min() + 0.25 * (cols.max() - cols.min()))
    cut = rgb[:bottom, left:]
    ids = segmenter.instances(cut)
    truth = whole[:bottom, left:]
    assert ids.max() >= 1
    found = ids > 0
    assert (found & truth).sum() / (found | truth).sum() > 0.8


def test_a_table_in_front_of_a_pasted_person_is_kept_out(segmenter):
    import skimage.data

    person_photo = _photo("synthetic-seed114.png")
    person = segmenter.instances(person_photo) > 0
    rows, cols = np.nonzero(person)
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    pixels, outline = person_photo[box], person[box]
    # A real photo as the background (scikit-image's coffee cup), the person standing on it.
    background = np.asarray(Image.fromarray(skimage.data.coffee()).resize((640, 640)), np.float32) / 255
    photo = background.copy()
    top, left = 640 - outline.shape[0], (640 - outline.shape[1]) // 2
    region = photo[top:, left:left + outline.shape[1]]
    region[outline[:region.shape[0], :region.shape[1]]] = pixels[outline][: region[outline].shape[0]]
    truth = np.zeros((640, 640), bool)
    truth[top:, left:left + outline.shape[1]] = outline[:640 - top, :region.shape[1]]
    # A wooden table top across the lower third, in front of the person.
    table = np.zeros((640, 640), bool)
    table[440:520] = True
    grain = 0.08 * np.sin(np.arange(640) / 3.0)[None, :, None]
    photo[table] = (np.array([0.45, 0.28, 0.15]) + grain + np.zeros((640, 640, 3)))[table]
    truth &= ~table
    ids = segmenter.instances(photo.astype(np.float32))
    assert ids.max() >= 1
    assert (ids[table] > 0).mean() < 0.1
    # The person above the table is found whole. (What shows below it is not: neither the
    # pose model's nor the selfie segmentation sees the legs under a table as a person's.)
    found, above = ids[:440] > 0, truth[:440]
    assert (found & above).sum() / (found | above).sum() > 0.8


def test_a_sure_body_the_pose_model_cannot_place_is_segmented_on_its_own(segmenter):
    from relief.core.resample import detector_copy, detector_map
    from relief.persons import DETECTION_SIDE

    # The example portrait as the pose model sees it behind a railing: it places nobody.
    rgb = _photo("grace_hopper.jpg")
    work, _ = detector_copy(rgb, DETECTION_SIDE)
    truth = detector_map((segmenter.instances(rgb) > 0).astype(np.float32), work.shape[1::-1]) > 0.5
    bodies = segmenter._detectors.body_boxes(work)["nanodet"]
    nobody = np.zeros(work.shape[:2], np.uint8)
    labels = nobody.copy()
    probability = segmenter._segmented_bodies(work, bodies, labels)
    # NanoDet's sure box is segmented on its crop: she is a person, on her own outline.
    assert labels.max() == 1 and (probability[labels == 1] > 0.5).all() and not probability[labels == 0].any()
    found = labels == 1
    assert (found & truth).sum() / (found | truth).sum() > 0.8
    # A box a found person already fills is not segmented again.
    taken = truth.astype(np.uint8)
    assert not segmenter._segmented_bodies(work, bodies, taken).any() and taken.max() == 1
    # The same body a twentieth of the photo tall (a sign on a post, to the selfie model) is not a person.
    small = np.zeros_like(work)
    h, w = work.shape[0] // 20, work.shape[1] // 20
    small[:h, :w] = np.asarray(Image.fromarray(work).resize((w, h)))
    labels = nobody.copy()
    tiny = [((x0 / 20, y0 / 20, x1 / 20, y1 / 20), score) for (x0, y0, x1, y1), score in bodies]
    assert not segmenter._segmented_bodies(small, tiny, labels).any() and labels.max() == 0


def test_a_search_keeps_only_the_persons_a_face_or_a_body_box_vouches_for(segmenter):
    from relief.core.resample import detector_copy
    from relief.persons import DETECTION_SIDE, _partition, explained

    # Two persons side by side: the whole photo's pose call finds the more prominent one.
    work, _ = detector_copy(_photo("synthetic-seed117.png"), DETECTION_SIDE)
    rows, cols = work.shape[:2]
    bones = segmenter._detectors.bones
    with segmenter._detectors.quiet():
        found = segmenter._whole_persons_in(work, (0, 0, cols, rows))
    assert len(found) == 1
    labels = _partition(found, bones, (rows, cols))
    bodies = [box for box, _ in segmenter._detectors.body_boxes(work)["nanodet"]]

    def search(vouchers):
        persons = list(found)
        after = segmenter._search(work, (0, 0, cols, rows), persons, labels.copy(), bones,
                                  lambda person: explained(person, faces=[], bodies=vouchers))
        return persons, after

    # Searched again with her painted out, the other person is found: NanoDet boxes them.
    persons, after = search(bodies)
    assert len(persons) == 2 and after.max() == 2
    # Nothing vouching for the find, nothing is added.
    persons, after = search([])
    assert persons == found and np.array_equal(after, labels)
    # A search's find needs a surer NanoDet box than a candidate's (the pose model fits bodies
    # to a facade left when the persons are painted out, which NanoDet half-sees at 0.11):
    # the other person's box still vouches, a weak one is dropped, HOG's windows stay.
    sure = segmenter._search_vouchers(segmenter._detectors.body_boxes(work))
    persons, after = search([box for boxes in sure.values() for box, _ in boxes])
    assert len(persons) == 2 and after.max() == 2
    weak, window = ((0, 0, 50, 90), 0.15), ((0, 0, 50, 90), 0.6)
    assert segmenter._search_vouchers({"nanodet": [weak], "hog": [window]}) == {"nanodet": [], "hog": [window]}


def test_a_window_or_tile_is_searched_only_where_something_hints_at_a_person():
    from relief.detectors import Candidate
    from relief.persons import PersonSegmenter

    tile = Candidate((0, 0, 100, 100), "tile")
    worth = PersonSegmenter._worth_searching
    empty = np.zeros((200, 200), np.float32)
    assert not worth(tile, [], empty)
    assert not worth(tile, [(90, 20, 150, 80)], empty)  # its centre elsewhere
    assert worth(tile, [(20, 20, 40, 80)], empty)
    sure = empty.copy()
    sure[10:20, 10:20] = 0.9  # 1% of the tile
    assert worth(tile, [], sure) and not worth(tile, [], sure[::-1, ::-1])
    # Every other candidate is searched.
    assert worth(Candidate((0, 0, 100, 100), "body"), [], empty)
    assert worth(Candidate((0, 0, 100, 100), "whole photo"), [], None)


def test_a_found_person_explains_one_hint_of_each_detector():
    from relief.persons import Person, PersonSegmenter

    hints = PersonSegmenter._hints
    left, right = (20, 20, 40, 80), (30, 20, 52, 80)  # two pedestrians side by side
    assert hints({"nanodet": [(left, 0.2)]}, []) == []  # NanoDet unsure
    face = (40, 40, 50, 50)
    assert hints({"nanodet": [(left, 0.5)], "hog": [(right, 0.6)]}, [face]) == [left, right, face]
    probability = np.zeros((200, 200), np.float32)
    probability[21:80, 21:41] = 0.9  # found: the left one
    found = [Person(np.array([[25.0, 30.0], [35.0, 70.0]]), np.array([0, 1]), probability, 0.9)]
    # The person explains the box it matches best, not its neighbour's, and each detector's.
    assert hints({"nanodet": [(left, 0.5), (right, 0.5)], "hog": [(left, 0.9)]}, [], found) == [right]
    assert hints({"nanodet": [((120, 20, 140, 80), 0.5)]}, [], found) == [(120, 20, 140, 80)]
    # A face on its outline is explained, a second face on it is not.
    faces = [(25, 22, 35, 30), (26, 50, 34, 58), (150, 150, 160, 160)]
    assert hints({}, faces, found) == faces[1:]


@pytest.mark.parametrize("name", ["coffee", "logo", "chelsea"])
def test_a_photo_without_people_has_no_person(segmenter, name):
    import skimage.data

    # A cup of coffee and a logo, which the selfie segmentation marks as sure as a close-up of
    # a person, with no face and no sure body box on them; a cat, on which NanoDet sees a
    # person (0.59) but a dog (0.31) in the same cell.
    image = getattr(skimage.data, name)()[..., :3]
    assert segmenter.instances(image.astype(np.float32) / 255).max() == 0


def test_a_close_up_needs_a_face_the_face_mesh_places_or_a_body_box(segmenter):
    import skimage.data

    from relief.core.resample import detector_copy
    from relief.persons import CLOSE_UP_SCORE, DETECTION_SIDE, PersonSegmenter

    detectors = segmenter._detectors
    portrait, _ = detector_copy(_photo("grace_hopper.jpg"), DETECTION_SIDE)
    with detectors.quiet():
        (face,) = detectors.faces(portrait)
    assert detectors.face_meshed(portrait, face)
    cup, _ = detector_copy(skimage.data.coffee().astype(np.float32) / 255, DETECTION_SIDE)
    rows, cols = cup.shape[:2]
    assert not detectors.face_meshed(cup, (cols * 0.3, rows * 0.2, cols * 0.7, rows * 0.8))

    # A sure selfie region apart from everyone, with a face box on it.
    probability = np.zeros((200, 200), np.float32)
    probability[40:180, 50:150] = 0.95
    region_face = (80.0, 50.0, 120.0, 90.0)

    def added(faces, bodies, face_ok):
        labels = np.zeros((200, 200), np.uint8)
        return int(PersonSegmenter._add_close_ups(probability, labels, faces, bodies, face_ok=face_ok).sum())

    assert added([region_face], [], face_ok=lambda f: True) > 0
    assert added([region_face], [], face_ok=lambda f: False) == 0
    assert added([], [], face_ok=lambda f: True) == 0
    assert added([], [((50.0, 40.0, 150.0, 180.0), CLOSE_UP_SCORE + 0.1)], face_ok=lambda f: False) > 0
    assert added([], [((50.0, 40.0, 150.0, 180.0), CLOSE_UP_SCORE - 0.1)], face_ok=lambda f: False) == 0


def test_a_pose_lying_flat_needs_a_face_or_a_sure_body_box(segmenter):
    from relief.persons import LYING_SCORE, Person

    # A pose laid along a table top's edge (as the pose model fits one to a band of table
    # across a photo): its landmarks in a strip 30 px tall and 400 px wide, its outline the
    # band; and the same pose stood upright (the band transposed).
    rng = np.random.default_rng(0)
    points = np.stack([rng.uniform(100, 500, 17), rng.uniform(300, 330, 17)], axis=1)
    band = np.zeros((600, 600), np.float32)
    band[280:350, 80:520] = 1.0
    flat = Person(points, np.arange(17), band, confidence=0.9)
    upright = Person(points[:, ::-1].copy(), np.arange(17), band.T.copy(), confidence=0.9)
    assert segmenter._lying(flat) and not segmenter._lying(upright)

    def box(person):
        return tuple(float(v) for v in person.outline_box())

    unsure = LYING_SCORE - 0.07  # NanoDet's 0.33 on the benchmark's table band
    assert segmenter._vouched(upright, [], {"nanodet": [(box(upright), unsure)]})
    assert not segmenter._vouched(flat, [], {"nanodet": [(box(flat), unsure)], "hog": [(box(flat), 1.2)]})
    assert segmenter._vouched(flat, [], {"nanodet": [(box(flat), LYING_SCORE + 0.05)]})
    # A sure box of someone standing behind the table, reaching into the band (IoU 0.4 with
    # its box), does not; the same overlap vouches for a person upright, even unsure.
    behind = (80.0, 200.0, 400.0, 350.0)
    assert not segmenter._vouched(flat, [], {"nanodet": [(behind, LYING_SCORE + 0.05)]})
    assert segmenter._vouched(upright, [], {"nanodet": [((200.0, 80.0, 350.0, 400.0), unsure)]})
    # A face on it vouches for a lying person (someone lying on a beach, face to the camera).
    assert segmenter._vouched(flat, [(280.0, 285.0, 340.0, 345.0)], {"nanodet": []})


def test_a_pose_whose_torso_lies_flat_lies_though_its_arms_are_raised(segmenter):
    from relief.persons import Person

    # The pose the pose model laid along a table top across the real-background set's photo
    # (its 18 visible landmarks, working-copy pixels): head at the right, hips at the left,
    # the torso level, the arms raised above the table out of the landmarks' strip (84 px
    # tall and 313 wide: not a strip of a quarter).
    points = np.array([[494, 498], [508, 509], [508, 513], [507, 518], [509, 500], [510, 498], [510, 496],
                       [498, 532], [502, 504], [477, 509], [479, 496], [412, 540], [426, 506], [291, 464],
                       [301, 460], [290, 456], [197, 525], [207, 500]], float)
    indices = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 16, 18, 23, 24])
    empty = np.zeros((768, 768), np.float32)
    assert segmenter._lying(Person(points, indices, empty, 0.98))

    def pose(shoulders, hips):
        head = (shoulders[0], shoulders[1] - 40)
        return Person(np.array([head, shoulders, shoulders, hips, hips], float), np.array([0, 11, 12, 23, 24]),
                      empty, 0.9)

    assert not segmenter._lying(pose((300, 200), (300, 400)))  # standing
    assert not segmenter._lying(pose((380, 250), (300, 330)))  # bending at 45 degrees
    assert segmenter._lying(pose((500, 320), (300, 360)))  # lying, the torso 11 degrees off level
    # Without both a shoulder and a hip in view only the strip decides.
    assert not segmenter._lying(Person(points[:16], indices[:16], empty, 0.98))


def test_pose_calls_on_threads_give_the_masks_of_one_thread(monkeypatch):
    import relief.detectors
    from relief.persons import PersonSegmenter

    segmenters = []
    for threads in (1, 3):
        monkeypatch.setattr(relief.detectors, "POSE_THREADS", threads)
        segmenters.append(PersonSegmenter())
    for photo in (_photo("synthetic-seed117.png"), _astronaut()):
        alone, threaded = (segmenter.instances(photo) for segmenter in segmenters)
        assert alone.max() >= 1 and np.array_equal(alone, threaded)


def test_candidates_of_one_box_share_a_pose_call(segmenter):
    """On the example portrait the whole photo, the face's grown box and NanoDet's box are
    one box: the pose model runs once on it, and the ids are those of a call per candidate
    (the code before)."""
    from relief.persons import PersonSegmenter

    class RepeatedBoxesSegmenter(PersonSegmenter):
        def _search_boxes(self, work, chosen):
            finds = self._detectors.map(lambda candidate: self._whole_persons_in(work, candidate.box), chosen)
            return [person for found in finds for person in found]

    portrait = _photo("grace_hopper.jpg")
    counts = []
    for method in (segmenter, RepeatedBoxesSegmenter(detectors=segmenter._detectors)):
        calls = []
        poses = method._detectors.poses
        method._detectors.poses = lambda image: calls.append(image.shape) or poses(image)
        try:
            ids = method.instances(portrait)
        finally:
            del method._detectors.poses
        counts.append((len(calls), ids))
    (shared, ids), (repeated, before) = counts
    assert ids.max() == 1 and np.array_equal(ids, before)
    assert shared <= repeated - 2


def test_the_faces_of_the_photo_just_searched_are_the_searchs_not_detected_again(monkeypatch):
    """After ``instances`` of a photo, ``faces`` of that same array returns the face boxes the
    search found (the canvases' step asks for them), without a face detector call; those of
    any other array, an equal copy included, are detected, and are the same boxes. A long
    photo (searched in windows) too."""
    from relief.persons import PersonSegmenter

    segmenter = PersonSegmenter()
    portrait = _photo("grace_hopper.jpg")
    row = np.ascontiguousarray(np.tile(_astronaut(), (1, 3, 1)))  # 3:1, searched in windows
    for rgb in (portrait, row):
        segmenter.instances(rgb)
        calls = []
        detect = segmenter._detectors.faces
        monkeypatch.setattr(segmenter._detectors, "faces", lambda work: calls.append(1) or detect(work))
        remembered = segmenter.faces(rgb)
        assert not calls and remembered
        assert segmenter.faces(rgb.copy()) == remembered and calls
        monkeypatch.undo()
    assert len(segmenter.faces(row)) == 3


def test_a_tiny_pose_in_a_portraits_hair_is_part_of_the_portrait():
    """The example portrait at 3000x4000 px: the pose model also fits a whole skeleton, 75 px
    across, into the hair beside the ear (the portrait's own is 1714 px), its outline 68%
    inside the portrait's; it is a part of her, not a second person."""
    import cv2

    from relief.persons import PersonSegmenter

    large = np.clip(cv2.resize(_photo("grace_hopper.jpg"), (3000, 4000), interpolation=cv2.INTER_LANCZOS4), 0, 1)
    ids = PersonSegmenter().instances(large)
    assert ids.max() == 1 and (ids > 0).mean() > 0.5


@pytest.mark.parametrize("name, skipped", [("grace_hopper.jpg", True), ("synthetic-seed117.png", False)])
def test_hog_is_skipped_in_a_photo_one_person_fills(segmenter, name, skipped, monkeypatch):
    """The example portrait, which its sitter fills, is searched without HOG and gets the ids
    it got with it; a photo of two persons standing apart still runs HOG."""
    from relief.persons import PersonSegmenter

    detectors = segmenter._detectors
    calls = []
    windows = detectors._hog_windows
    monkeypatch.setattr(detectors, "_hog_windows", lambda work: calls.append(work.shape) or windows(work))
    photo = _photo(name)
    ids = segmenter.instances(photo)
    assert bool(calls) is not skipped
    monkeypatch.setattr(detectors, "hog_skip_area", float("inf"))
    always = PersonSegmenter(detectors=detectors).instances(photo)
    assert len(calls) >= 1 and np.array_equal(ids, always)
