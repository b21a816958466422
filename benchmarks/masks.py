"""Benchmark of the automatic person masks: every person found, each outlined on its own.

Three photo sets with exact instance masks, from a shard folder (default data/v3-256),
every photo upscaled to 1024 pixels (the size a user's photo is searched at; the true
outlines upsampled smoothly, as the photo's):

1. Rendered photos with 1-3 persons across all framings of the recipe: every 4th view of
   every scene, one of its lights in turn (at least 200 photos).
2. Crowded photos: 4-8 persons cut out of rendered photos with their instance masks,
   scaled, and pasted side by side and in front of one another onto a rendered photo's
   background (the persons it already shows stay; later ones hide earlier ones).

A true person counts when at least 0.05% of the photo shows it (a 40x13 pixel person at
1024 px). Figures per method: persons found (matched one to one to a predicted person with
IoU >= 0.5), mean instance IoU (over true persons, 0 for one not found), false persons per
photo (a predicted person less than half of which lies on true persons), the boundary
F-score of the persons' outline at 2 pixels, merged persons
(a predicted person covering 30% or more of two true ones), split persons (a true person
of whom two predicted persons each cover 20% or more), seconds per photo. Goals: 95% found
and mean IoU 0.90 on sets 1 and 3, 85% found on set 2, at most 0.05 false persons per
photo, boundary F at least 0.8, at most 0.5 s per photo. The new method runs beside itself
without the outline refinement and the previous iterative pose method (``--methods``).

3. Real backgrounds: 1-3 rendered persons (cut out with their exact outlines, pasted with a
   smooth edge, some cut by the frame) on real photographs without people (OpenCV's sample
   photos where Debian's opencv-doc is installed, scikit-image's, and perspective views of
   the light cache's panoramas), half of them with a table top or a railing cut out of
   another real photo in front, which the true ids exclude.
4. People-free photos: real photographs without a person (OpenCV's samples where Debian's
   opencv-doc is installed: a facade, fruit, a baboon, a puppy, a circuit board...;
   scikit-image's coffee, rocket and cat), whole, at their own size: every id is a false
   person.
5. Held-out lights (``--heldout``, default data/v2-heldout): every view of other scenes
   rendered under the validation lights only, whose backgrounds (HDRIs) sets 1 and 2 do
   not show.

Sets 1 and 2 come from the first 80 shards. (A person network of our own, trained on the
later ones and scored here once, lost to the detectors alone: docs/training.md.)

    python benchmarks/masks.py [--data DIR] [--scenes 80] [--photos 240] [--crowded 60] [--real 120]
                               [--seed 0] [--heldout DIR] [--methods new,unrefined,old] [--pose-complexity 1|2]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import time
from pathlib import Path

import numpy as np
from PIL import Image
from several_poses import SeveralPosesDetectors

from relief.core.resample import detector_map
from relief.detectors import Detectors
from relief.labels import renumber
from relief.persons import LYING_SHARE, MIN_PERSON_SHARE, PersonSegmenter
from relief.shards import iter_samples, list_shards
from train.crowds import MIN_SHARE, composite, cutouts_and_backgrounds

from old_masks import IterativePoseSegmenter

ROOT = Path(__file__).resolve().parents[1]
SIDE = 1024


def shards_digest(shards: list[Path]) -> str:
    """The first 12 hex digits of the SHA-256 of the shards' names and indices (which hold
    every member's SHA-256): two runs on the same photos print the same digest, a rebuild
    whose renders differ prints another."""
    digest = hashlib.sha256()
    for shard in shards:
        digest.update(shard.name.encode())
        digest.update(shard.with_name(shard.stem + ".index.json").read_bytes())
    return digest.hexdigest()[:12]


def rendered_set(shards: list[Path], count: int, every: int = 4) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(rgb float32 (S, S, 3), instance ids (S, S) uint8, framing) for every ``every``-th view."""
    photos = []
    for shard in shards:
        for sample in iter_samples(shard):
            view = int(sample.meta.get("view", 0))
            if view % every:
                continue
            rgb = sample.photos[(view // every) % len(sample.photos)]
            framing = (sample.meta.get("camera") or {}).get("framing", "?")
            photos.append((_up(rgb), _up_ids(sample.mask), framing))
            if len(photos) >= count:
                return photos
    return photos


def crowded_set(shards: list[Path], count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Composites of 4-8 rendered persons (``train.crowds``)."""
    rng = np.random.default_rng(seed)
    cutouts, backgrounds = cutouts_and_backgrounds(shards)
    return [(*composite(backgrounds, cutouts, rng, SIDE), "crowd") for _ in range(count)]


OPENCV_PHOTOS = Path("/usr/share/doc/opencv-doc/examples/data")
# Photos without people: OpenCV's samples (Debian's opencv-doc, where installed) and
# scikit-image's (in its wheel).
BACKGROUND_PHOTOS = ("building.jpg", "home.jpg", "leuvenA.jpg", "leuvenB.jpg", "aero1.jpg", "aero3.jpg", "stuff.jpg",
                     "graf1.png")


# More photos without people, for the people-free set (the backgrounds' too).
PEOPLE_FREE_PHOTOS = BACKGROUND_PHOTOS + ("aloeL.jpg", "apple.jpg", "baboon.jpg", "board.jpg", "box_in_scene.png",
                                          "butterfly.jpg", "chicky_512.png", "ela_original.jpg", "fruits.jpg",
                                          "graf3.png", "licenseplate_motion.jpg", "orange.jpg", "rubberwhale1.png",
                                          "smarties.png", "squirrel_cls.jpg")


def people_free_set() -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Real photographs without a person, whole, at their own size, ``(H, W, 3)`` float32
    with all-zero true ids: OpenCV's (where installed) and scikit-image's."""
    import skimage.data

    photos = [skimage.data.coffee(), skimage.data.rocket(), skimage.data.chelsea()]
    photos += [np.array(Image.open(OPENCV_PHOTOS / name).convert("RGB")) for name in PEOPLE_FREE_PHOTOS
               if (OPENCV_PHOTOS / name).exists()]
    return [(photo.astype(np.float32) / 255, np.zeros(photo.shape[:2], np.uint8), "people-free") for photo in photos]


def real_backgrounds(side: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Real photographs without people, ``(side, side, 3)`` float32: square crops of the
    photos above and perspective views of the light cache's panoramas (real photographs of
    places; at 512 px across 360 degrees they are soft, as a portrait lens' background is)."""
    import skimage.data

    photos = [skimage.data.coffee(), skimage.data.rocket()]
    for name in BACKGROUND_PHOTOS:
        if (OPENCV_PHOTOS / name).exists():
            photos.append(np.array(Image.open(OPENCV_PHOTOS / name).convert("RGB")))
    crops = []
    for photo in photos:
        rows, cols = photo.shape[:2]
        size = min(rows, cols)
        top, left = int(rng.integers(rows - size + 1)), int(rng.integers(cols - size + 1))
        crops.append(_square(photo[top:top + size, left:left + size], side))
    for path in sorted((ROOT / ".cache" / "hdri").glob("*.exr")):
        crops.append(_perspective(path, side, yaw=float(rng.uniform(0, 2 * np.pi))))
    return crops


def _square(photo: np.ndarray, side: int) -> np.ndarray:
    return np.asarray(Image.fromarray(photo).resize((side, side), Image.Resampling.BICUBIC), np.float32) / 255


def _perspective(path: Path, side: int, yaw: float, fov_deg: float = 70.0) -> np.ndarray:
    """A level view of an equirectangular panorama, tone mapped as the renders are."""
    import cv2
    import OpenEXR

    from datagen.tonemap import tonemap_photo

    panorama = OpenEXR.File(str(path)).channels()["RGB"].pixels.astype(np.float32)
    rows, cols = panorama.shape[:2]
    half = np.tan(np.radians(fov_deg) / 2)
    v, u = np.mgrid[0:side, 0:side].astype(np.float32)
    x, y = (u / (side - 1) * 2 - 1) * half, (1 - v / (side - 1) * 2) * half
    longitude = yaw + np.arctan2(x, 1.0)
    latitude = np.arctan2(y, np.hypot(x, 1.0))
    map_x = ((longitude / (2 * np.pi)) % 1.0) * cols
    map_y = (0.5 - latitude / np.pi) * rows
    view = cv2.remap(panorama, map_x.astype(np.float32), map_y.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_WRAP)
    return tonemap_photo(np.nan_to_num(view), key=0.18).astype(np.float32) / 255


def real_background_set(shards: list[Path], count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Rendered persons (exact outlines, pasted with a smooth edge) on real photographs, 1-3
    per photo, some cut by the frame, half of the photos with something in front of them (a
    table top or a railing cut out of another real photo), which the true ids exclude."""
    rng = np.random.default_rng(seed + 1)
    cutouts, _ = cutouts_and_backgrounds(shards)
    backgrounds = real_backgrounds(SIDE, rng)
    photos = []
    while len(photos) < count:
        rgb = backgrounds[int(rng.integers(len(backgrounds)))].copy()
        ids = np.zeros((SIDE, SIDE), np.uint8)
        for k in range(1, int(rng.integers(1, 4)) + 1):
            pixels, person = cutouts[int(rng.integers(len(cutouts)))]
            height = int(SIDE * rng.uniform(0.35, 0.9))
            width = max(8, int(person.shape[1] * height / person.shape[0]))
            if width >= SIDE:
                continue
            pixels = np.asarray(Image.fromarray(pixels).resize((width, height), Image.Resampling.BICUBIC),
                                np.float32) / 255
            alpha = np.asarray(Image.fromarray(person.astype(np.float32)).resize((width, height),
                                                                                 Image.Resampling.BILINEAR))
            top = int(rng.integers(SIDE - height, SIDE - height // 2 + 1)) if rng.random() < 0.4 else SIDE - height
            left = int(rng.integers(-width // 3, SIDE - 2 * width // 3))
            _blend(rgb, ids, pixels, np.clip(alpha, 0, 1), top, left, k)
        if rng.random() < 0.5:
            _clutter(rgb, ids, backgrounds[int(rng.integers(len(backgrounds)))], rng)
        ids = renumber(ids, min_share=MIN_SHARE)
        if ids.max():
            photos.append((rgb, ids, "real background"))
    return photos


def _blend(rgb, ids, pixels, alpha, top, left, new_id) -> None:
    rows, cols = alpha.shape
    r0, c0, r1, c1 = max(0, top), max(0, left), min(SIDE, top + rows), min(SIDE, left + cols)
    if r1 <= r0 or c1 <= c0:
        return
    a = alpha[r0 - top:r1 - top, c0 - left:c1 - left, None]
    rgb[r0:r1, c0:c1] = a * pixels[r0 - top:r1 - top, c0 - left:c1 - left] + (1 - a) * rgb[r0:r1, c0:c1]
    ids[r0:r1, c0:c1][a[..., 0] > 0.5] = new_id


def _clutter(rgb, ids, texture, rng) -> None:
    """A table top (a band with a darker edge) or a railing (two rails on posts) across the
    lower part of the photo, in front of the persons, textured with another real photo."""
    import cv2

    cover = np.zeros((SIDE, SIDE), np.uint8)
    top = int(SIDE * rng.uniform(0.55, 0.8))
    if rng.random() < 0.5:  # a table top seen a little from above, and its front
        skew = int(SIDE * rng.uniform(0.02, 0.1))
        band = int(SIDE * rng.uniform(0.08, 0.2))
        polygon = np.array([(-skew, top + band), (skew, top), (SIDE - skew, top), (SIDE + skew, top + band)], np.int32)
        cv2.fillPoly(cover, [polygon], 1)
        cover[top + band:top + band + int(SIDE * 0.05)] = 1
    else:  # a railing
        for rail in (top, top + int(SIDE * 0.15)):
            cover[rail:rail + int(SIDE * 0.02)] = 1
        for post in range(int(rng.integers(0, 80)), SIDE, int(SIDE * rng.uniform(0.1, 0.25))):
            cover[top:, post:post + int(SIDE * 0.02)] = 1
    tint = rng.uniform(0.4, 0.9)
    soft = cv2.GaussianBlur(cover.astype(np.float32), (3, 3), 0)[..., None]
    rgb[:] = soft * texture * tint + (1 - soft) * rgb
    ids[cover > 0] = 0


def boundary_f(truth: np.ndarray, predicted: np.ndarray, tolerance: int = 2) -> float:
    """The boundary F-score of the persons' union: outline pixels of each within
    ``tolerance`` pixels of the other's (precision, recall), their harmonic mean."""
    from scipy.ndimage import binary_erosion, distance_transform_edt

    def outline(mask):
        return mask & ~binary_erosion(mask)

    true_edge, pred_edge = outline(truth > 0), outline(predicted > 0)
    if not true_edge.any() or not pred_edge.any():
        return float(true_edge.any() == pred_edge.any())
    precision = (distance_transform_edt(~true_edge)[pred_edge] <= tolerance).mean()
    recall = (distance_transform_edt(~pred_edge)[true_edge] <= tolerance).mean()
    return float(2 * precision * recall / max(precision + recall, 1e-9))


def score(truth: np.ndarray, predicted: np.ndarray) -> dict:
    """Per-photo counts: true persons, found, IoU sum, merged, split, false persons (a
    predicted person less than half of which lies on true persons) and the boundary F."""
    true_ids = [k for k in np.unique(truth)[1:] if (truth == k).mean() >= MIN_SHARE]
    pred_ids = list(np.unique(predicted)[1:])
    iou = np.zeros((len(true_ids), len(pred_ids)))
    cover = np.zeros_like(iou)  # share of true person i covered by predicted j
    for i, t in enumerate(true_ids):
        true_mask = truth == t
        for j, p in enumerate(pred_ids):
            pred_mask = predicted == p
            inter = (true_mask & pred_mask).sum()
            if inter:
                iou[i, j] = inter / (true_mask | pred_mask).sum()
                cover[i, j] = inter / true_mask.sum()
    best = np.zeros(len(true_ids))
    used = set()
    for flat in np.argsort(-iou, axis=None):  # greedy one-to-one matching by IoU
        i, j = np.unravel_index(flat, iou.shape)
        if iou[i, j] <= 0:
            break
        if best[i] == 0 and j not in used:
            best[i] = iou[i, j]
            used.add(j)
    merged = sum(int((cover[:, j] >= 0.3).sum()) for j in range(len(pred_ids)) if (cover[:, j] >= 0.3).sum() >= 2)
    split = int(((cover >= 0.2).sum(axis=1) >= 2).sum())
    people = truth > 0
    false = sum(int(((predicted == p) & people).sum() < 0.5 * (predicted == p).sum()) for p in pred_ids)
    return {"persons": len(true_ids), "found": int((best >= 0.5).sum()), "iou": float(best.sum()),
            "merged": merged, "split": split, "false": false, "boundary": boundary_f(truth, predicted)}


def run(method, photos) -> dict:
    totals = {"persons": 0, "found": 0, "iou": 0.0, "merged": 0, "split": 0, "false": 0, "boundary": 0.0}
    seconds = []
    for rgb, truth, _ in photos:
        started = time.perf_counter()
        predicted = method.instances(rgb)
        seconds.append(time.perf_counter() - started)
        for key, value in score(truth, predicted).items():
            totals[key] += value
    persons = max(totals["persons"], 1)
    return {"photos": len(photos), "persons": totals["persons"], "found": totals["found"] / persons,
            "iou": totals["iou"] / persons, "merged": totals["merged"], "split": totals["split"],
            "false": totals["false"] / max(len(photos), 1), "boundary": totals["boundary"] / max(len(photos), 1),
            "seconds": float(np.median(seconds))}


def _up(rgb: np.ndarray) -> np.ndarray:
    image = Image.fromarray(rgb).resize((SIDE, SIDE), Image.Resampling.BICUBIC)
    return np.array(image, np.float32) / 255


def _up_ids(ids: np.ndarray) -> np.ndarray:
    """Ids at SIDE with smooth outlines: each person's mask resized bilinearly as a float,
    the pixel given to the largest (above 0.5), as the bicubic photo's outline runs."""
    layers = [np.zeros((SIDE, SIDE), np.float32) + 0.5]
    keys = [0]
    for k in np.unique(ids)[1:]:
        layers.append(np.asarray(Image.fromarray((ids == k).astype(np.float32)).resize((SIDE, SIDE),
                                                                                      Image.Resampling.BILINEAR)))
        keys.append(int(k))
    return np.array(keys, np.uint8)[np.argmax(np.stack(layers), axis=0)]


def _use_pose_complexity(complexity: int) -> None:
    """Every Detectors made from now on runs mediapipe's pose model of this complexity."""
    import relief.detectors as detectors

    original = detectors.Detectors.__init__

    def init(self, *, verbose: bool = False):
        original(self, verbose=verbose)
        mp = detectors.load_mediapipe()
        self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=complexity,
                                            enable_segmentation=True)

    detectors.Detectors.__init__ = init


class UnrefinedSegmenter(PersonSegmenter):
    """The detection-first persons without the outline refinement (the detectors' soft
    masks thresholded and upsampled), to measure what the refinement gives."""

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        labels, _ = self.detect(rgb)
        rows, cols = rgb.shape[:2]
        return detector_map(renumber(labels, min_share=MIN_PERSON_SHARE), (cols, rows), nearest=True)


class GridlessDetectors(Detectors):
    """The detectors without the fixed window and tile candidates (the whole photo, faces,
    NanoDet's and HOG's bodies only): do those still find anyone the others do not lead to?"""

    def candidates(self, work, bodies=None):
        return [c for c in super().candidates(work, bodies) if c.source not in ("window", "tile")]


class TwoBodyPoseSegmenter(PersonSegmenter):
    """The detection-first persons before two rules (2026-12-17): a pose fitted across two
    others kept as a third (``relief.persons._across_two``), one body fitted twice on
    outlines that hold each other's landmarks kept twice (``_same_body_twice``)."""

    def detect(self, rgb: np.ndarray):
        import relief.persons as persons

        rules = persons._across_two, persons._same_body_twice
        persons._across_two = persons._same_body_twice = lambda *args: False
        try:
            return super().detect(rgb)
        finally:
            persons._across_two, persons._same_body_twice = rules


class BoxOnlyPoseSegmenter(PersonSegmenter):
    """The detection-first persons before a sure body box the pose model cannot explain was
    segmented on its own (``PersonSegmenter._segmented_bodies``, 2026-12-21)."""

    def _segmented_bodies(self, work, bodies, labels):
        return np.zeros(labels.shape, np.float32)


class UnvouchedSearchSegmenter(PersonSegmenter):
    """The detection-first persons before the searches' finds had to be vouched for too
    (``relief.persons.explained``, 2026-12-21)."""

    def _search(self, work, box, persons, labels, bones, vouched=None):
        return super()._search(work, box, persons, labels, bones)


class UnvouchedCloseUpsSegmenter(PersonSegmenter):
    """The detection-first persons before a close-up needed NanoDet to find a person on it or
    a face the face mesh places (``relief.persons.CLOSE_UP_SCORE``, 2026-12-22)."""

    @staticmethod
    def _add_close_ups(probability, labels, faces, bodies, face_ok=None):
        anywhere = ((0.0, 0.0, 1.0, 1.0), 1.0)  # a sure box that vouches at IoU 0: as no box was asked for
        return PersonSegmenter._add_close_ups(probability, labels, faces, [anywhere], box_iou_at_least=0.0)


class UnmeshedCloseUpFacesSegmenter(PersonSegmenter):
    """The detection-first persons before a close-up's face had to be placed by the face mesh
    (2026-12-22)."""

    @staticmethod
    def _add_close_ups(probability, labels, faces, bodies, face_ok=None):
        return PersonSegmenter._add_close_ups(probability, labels, faces, bodies)


class HogAlwaysDetectors(Detectors):
    """The detectors before HOG was skipped in a photo one person fills (a sure NanoDet box
    over ``relief.detectors.HOG_SKIP_AREA`` of it, stop 44)."""

    hog_skip_area = float("inf")


class FineHogDetectors(Detectors):
    """The detectors before HOG's pyramid step went from 1.05 to 1.1 (2026-12-22)."""

    hog_scale = 1.05


class GridFirstSegmenter(PersonSegmenter):
    """The detection-first persons before the windows and tiles were searched after the
    other candidates, for what those left unexplained (``PersonSegmenter._search_candidates``,
    2026-12-22, stop 41): every candidate in one round, a window or tile wherever any hint's
    centre or the selfie segmentation was."""

    def _search_candidates(self, work, candidates, bodies, faces, selfie):
        hints = self._hints(bodies, faces)
        chosen = [candidate for candidate in candidates if self._worth_searching(candidate, hints, selfie)]
        return [person for found in self._detectors.map(lambda candidate: self._whole_persons_in(work, candidate.box),
                                                        chosen) for person in found]


class AllTilesSegmenter(GridFirstSegmenter):
    """The detection-first persons before windows and tiles needed a hint of a person to be
    searched (``PersonSegmenter._worth_searching``, 2026-12-22)."""

    @staticmethod
    def _worth_searching(candidate, hints, selfie) -> bool:
        return True


class WeakSearchVouchersSegmenter(PersonSegmenter):
    """The detection-first persons before a search's find needed a surer NanoDet box than
    the candidates' finds (``relief.persons.SEARCH_VOUCHER_SCORE``, 2026-12-22)."""

    @staticmethod
    def _search_vouchers(bodies):
        return bodies


class AnyOutlineFillsSegmenter(PersonSegmenter):
    """The detection-first persons before a found person's outline filled one NanoDet box at
    most (``PersonSegmenter._filled`` and ``_explained_bodies``, 2026-12-22): any outline
    overlapping a box by ``EXPLAINING_BOX_IOU`` filled it."""

    @staticmethod
    def _filled(boxes, outlines):
        from relief.persons import EXPLAINING_BOX_IOU, box_iou

        return {index for index, box in enumerate(boxes)
                if any(box_iou(box, outline) >= EXPLAINING_BOX_IOU for outline in outlines)}

    @classmethod
    def _explained_bodies(cls, boxes, outlines):
        return cls._filled(boxes, outlines)


class StripLyingSegmenter(PersonSegmenter):
    """The detection-first persons before a pose whose torso lies flat counted as lying
    (``relief.persons.LYING_TORSO_SLOPE``, stop 41): only its landmarks' strip did."""

    @staticmethod
    def _lying(person) -> bool:
        return bool(np.ptp(person.points[:, 1]) < LYING_SHARE * np.ptp(person.points[:, 0]))


class LyingAsUprightSegmenter(PersonSegmenter):
    """The detection-first persons before a pose lying flat needed a face or a sure box
    (``relief.persons.LYING_SCORE``, 2026-12-22)."""

    @staticmethod
    def _lying(person) -> bool:
        return False


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "v3-256")
    parser.add_argument("--photos", type=int, default=240)
    parser.add_argument("--crowded", type=int, default=60)
    parser.add_argument("--real", type=int, default=120, help="photos of rendered persons on real backgrounds")
    parser.add_argument("--methods", default="new,several,unrefined,old",
                        help="which of new, several (benchmarks/several_poses.py), unrefined, hog-only, "
                             "nanodet-only, no-grid, two-body, no-segmented-bodies, unvouched-search, "
                             "lying-as-upright, strip-lying, unvouched-close-ups, unmeshed-close-up-faces, "
                             "hog-1.05, all-tiles, grid-first, "
                             "weak-search-vouchers, any-outline-fills, guide-per-pass, "
                             "rivals-allowed, all-pairs, tiny-parts-kept, repeated-boxes, hog-always, old to run")
    parser.add_argument("--pose-complexity", type=int, choices=(1, 2), default=1,
                        help="the pose model of the new method: 1 (full, in mediapipe's wheel) or 2 (heavy: copy "
                             "pose_landmark_heavy.tflite from the npm package @mediapipe/pose into mediapipe's "
                             "modules/pose_landmark first)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenes", type=int, default=80,
                        help="use the first N shards only, so that a growing dataset gives the same photos")
    parser.add_argument("--heldout", type=Path, default=ROOT / "data" / "v2-heldout",
                        help="a shard folder of other scenes under the validation lights (every view is scored)")
    args = parser.parse_args()
    if args.pose_complexity != 1:
        _use_pose_complexity(args.pose_complexity)
    shards = list_shards(args.data)[:args.scenes]
    rendered = rendered_set(shards, args.photos)
    crowded = crowded_set(shards, args.crowded, args.seed)
    real = real_background_set(shards, args.real, args.seed)
    sets = [("rendered", rendered), ("crowded", crowded), ("real background", real), ("people-free", people_free_set())]
    if args.heldout is not None and list_shards(args.heldout):
        heldout = rendered_set(list_shards(args.heldout), 1000, every=1)
        sets.append(("held-out lights", heldout))
        print(f"held-out set: {len(heldout)} photos of {args.heldout} (other scenes, validation lights only; "
              f"their indices' SHA-256 {shards_digest(list_shards(args.heldout))})")
    framings = {}
    for _, _, framing in rendered:
        framings[framing] = framings.get(framing, 0) + 1
    print(
        f"machine: {os.cpu_count()} cores; {len(rendered)} rendered photos from {len(shards)} shards of "
        f"{args.data} ({framings}; their indices' SHA-256 {shards_digest(shards)}), "
        f"{len(crowded)} crowded composites, {len(real)} on real backgrounds; all at {SIDE} px"
    )
    goals = {"rendered": "goal: found >= 95%, IoU >= 0.90", "crowded": "goal: found >= 85%",
             "real background": "goal: found >= 95%, IoU >= 0.90",
             "held-out lights": "no goal: backgrounds sets 1 and 2 never show", "people-free": ""}
    known = {"new": ("new (detection first, refined outlines)", PersonSegmenter),
             "several": ("several persons per pose call",
                         lambda: PersonSegmenter(detectors=SeveralPosesDetectors())),
             "unrefined": ("new without the outline refinement", UnrefinedSegmenter),
             "hog-only": ("new without NanoDet's boxes (HOG's only)",
                          lambda: PersonSegmenter(detectors=Detectors(bodies=("hog",)))),
             "nanodet-only": ("new without HOG's boxes (NanoDet's only)",
                              lambda: PersonSegmenter(detectors=Detectors(bodies=("nanodet",)))),
             "no-grid": ("new without the window and tile candidates",
                         lambda: PersonSegmenter(detectors=GridlessDetectors())),
             "two-body": ("new before the across-two and same-body-twice rules", TwoBodyPoseSegmenter),
             "no-segmented-bodies": ("new before sure bodies were segmented on their own", BoxOnlyPoseSegmenter),
             "unvouched-search": ("new before the searches' finds were vouched for", UnvouchedSearchSegmenter),
             "lying-as-upright": ("new before lying poses needed a face or a sure box", LyingAsUprightSegmenter),
             "strip-lying": ("new before a torso lying flat made a lying pose", StripLyingSegmenter),
             "unvouched-close-ups": ("new before close-ups needed a NanoDet box or a meshed face",
                                     UnvouchedCloseUpsSegmenter),
             "unmeshed-close-up-faces": ("new before a close-up's face had to be meshed",
                                         UnmeshedCloseUpFacesSegmenter),
             "hog-1.05": ("new before HOG's pyramid step went to 1.1",
                          lambda: PersonSegmenter(detectors=FineHogDetectors())),
             "all-tiles": ("new before windows and tiles needed a hint of a person", AllTilesSegmenter),
             "grid-first": ("new before windows and tiles waited for the other candidates' finds",
                            GridFirstSegmenter),
             "weak-search-vouchers": ("new before a search's find needed a surer box", WeakSearchVouchersSegmenter),
             "any-outline-fills": ("new before an outline filled one body box at most", AnyOutlineFillsSegmenter),
             "guide-per-pass": ("new before the refinement kept the guide's statistics", GuidePerPassSegmenter),
             "rivals-allowed": ("new before a NanoDet cell needed the person clear of other classes",
                                RivalsAllowedSegmenter),
             "all-pairs": ("new before the part rules skipped persons apart", AllPairsSegmenter),
             "tiny-parts-kept": ("new before a tiny pose on a large person was a part of it", TinyPartsKeptSegmenter),
             "repeated-boxes": ("new before candidates of one box shared a pose call", RepeatedBoxesSegmenter),
             "hog-always": ("new before HOG was skipped in a photo one person fills",
                            lambda: PersonSegmenter(detectors=HogAlwaysDetectors())),
             "old": ("first (iterative pose)", IterativePoseSegmenter)}
    methods = [known[key] for key in args.methods.split(",")]
    for name, make in methods:
        method = make()
        for label, photos in sets:
            r = run(method, photos)
            if label == "people-free":
                print(f"{name}, {label}: {r['photos']} photos: false persons {r['false']:.3f} per photo "
                      f"(goal <= 0.05), {r['seconds']:.2f} s per photo")
                continue
            print(f"{name}, {label}: {r['photos']} photos, {r['persons']} persons: found {100 * r['found']:.1f}%, "
                  f"mean instance IoU {r['iou']:.3f}, merged {r['merged']}, split {r['split']}, "
                  f"false persons {r['false']:.3f} per photo (goal <= 0.05), boundary F at 2 px {r['boundary']:.3f} "
                  f"(goal >= 0.8), {r['seconds']:.2f} s per photo (goal <= 0.5 s, ratio {r['seconds'] / 0.5:.2f}); "
                  f"{goals[label]}")



class GuidePerPassSegmenter(PersonSegmenter):
    """The detection-first persons before the outline refinement kept the photo's window
    statistics across its passes (``relief.core.outline.GuidedFilter``, 2026-12-22): each
    of ``snap_mask``'s three passes computed them again."""

    @staticmethod
    def snap_mask(guide, soft, radius, eps=1e-3, *, passes=3, subsample=1):
        import relief.core.outline as outline

        soft = np.asarray(soft, np.float32)
        for _ in range(passes - 1):
            soft = (outline.GuidedFilter(guide, radius, eps, subsample=subsample)(soft) > 0.5).astype(np.float32)
        return np.clip(outline.GuidedFilter(guide, radius, eps, subsample=subsample)(soft), 0.0, 1.0)

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        from unittest import mock

        import relief.core.outline as outline

        with mock.patch.object(outline, "snap_mask", self.snap_mask):
            return super().instances(rgb)


class RivalsAllowedSegmenter(PersonSegmenter):
    """The detection-first persons before a NanoDet cell needed the person class clear of
    its rivals (``relief.person_detector.RIVAL_SHARE``, 2026-12-22)."""

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        from unittest import mock

        import relief.person_detector as person_detector

        with mock.patch.object(person_detector, "RIVAL_SHARE", np.inf):
            return super().instances(rgb)


class AllPairsSegmenter(PersonSegmenter):
    """The detection-first persons before ``relief.persons._without_parts`` skipped the pairs
    of persons apart (stop 41): every pair through ``_part_of``. The same ids."""

    @staticmethod
    def without_parts(persons, bones=(), boxes=()):
        import relief.persons as persons_module

        kept = [person for person in persons
                if not any(other is not person and persons_module._part_of(person, other, bones, boxes)
                           for other in persons)]
        return [person for person in kept
                if not persons_module._across_two(person, [other for other in kept if other is not person])]

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        from unittest import mock

        import relief.persons as persons_module

        with mock.patch.object(persons_module, "_without_parts", self.without_parts):
            return super().instances(rgb)


class TinyPartsKeptSegmenter(PersonSegmenter):
    """The detection-first persons before a pose ten times smaller than a person whose
    outline holds half of its own was a part of that person (``relief.persons.TINY_PART_SCALE``,
    stop 42)."""

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        from unittest import mock

        import relief.persons as persons_module

        with mock.patch.object(persons_module, "TINY_PART_SCALE", float("inf")):
            return super().instances(rgb)


class RepeatedBoxesSegmenter(PersonSegmenter):
    """The detection-first persons before candidates of one box shared one pose call
    (``PersonSegmenter._search_boxes``, stop 43): a call per candidate. The same ids."""

    def _search_boxes(self, work: np.ndarray, chosen: list) -> list:
        finds = self._detectors.map(lambda candidate: self._whole_persons_in(work, candidate.box), chosen)
        return [person for found in finds for person in found]


if __name__ == "__main__":
    main()
