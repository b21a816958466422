"""Benchmark of the body canvas and the person masks with OpenCV's masked copies (stop 49).

Numpy steps that broadcast a person's mask over an image's channels or visit the whole frame
for a small region were the costliest of their steps after the models themselves: the body
canvas greyed the photo around each person with ``np.where`` over the channels (18 ms of
its 100 ms at 1024 px) and drew its capsules on full coordinate grids; the person search
painted the found persons out by boolean indexing, took a person's box from the
coordinates of all its pixels and looked at each close-up region on the whole frame. They
are now OpenCV's masked copy (``cv2.copyTo``), broadcast rows and columns, the rows and
columns a mask reaches, and each region's own box. The earlier steps are kept here as the
reference, put back in turn in the same process (:func:`alternating`): ``BodyPoser.canvas``
and ``PersonSegmenter.instances`` on the example portrait at 1024 px, OpenCV's basketball1
and frame 700 of its pedestrian video (where Debian's opencv-doc is installed), median of 7
after a warm-up, the ratio new / earlier and whether the results are identical.

    python benchmarks/masked_copies.py
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
from alternating import alternating
from PIL import Image

import relief.canvas as canvas_module
import relief.persons as persons_module
from relief.canvas import POSE_SIDE, BodyPoser, _crop, body_capsules, capsule_box, capsule_surface
from relief.persons import PersonSegmenter, grown, median_colour

ROOT = Path(__file__).resolve().parents[1]
OPENCV = Path("/usr/share/doc/opencv-doc/examples/data")


def earlier_skeleton(self, rgb, person):
    """``BodyPoser.skeleton`` as it was: the box from every pixel's coordinates."""
    rows_idx, cols_idx = np.nonzero(person)
    if len(rows_idx) < 50:
        return None
    image = rgb if rgb.dtype == np.uint8 else np.rint(np.clip(rgb, 0, 1) * 255).astype(np.uint8)
    for margin in canvas_module.BODY_MARGINS:
        found = self._skeleton_in(image, person, (rows_idx.min(), rows_idx.max() + 1,
                                                  cols_idx.min(), cols_idx.max() + 1), margin)
        if found is not None:
            return found
    return None


def earlier_skeleton_in(self, image, person, box, margin):
    """``BodyPoser._skeleton_in`` as it was: the grey around the person by ``np.where``."""
    y0, y1, x0, x1 = box
    side = max(y1 - y0, x1 - x0)
    half = side / 2 + int(margin * side)
    cy, cx = (y0 + y1) / 2, (x0 + x1) / 2
    top, left, size = int(round(cy - half)), int(round(cx - half)), int(round(2 * half))
    crop = _crop(image, left, top, size)
    keep = _crop(person.astype(np.uint8)[..., None], left, top, size)[..., 0] > 0
    crop = np.where(keep[..., None], crop, 127).astype(np.uint8)
    scaled = np.asarray(Image.fromarray(crop).resize((POSE_SIDE, POSE_SIDE), Image.Resampling.BILINEAR))
    result = self._pose.process(np.ascontiguousarray(scaled))
    if result.pose_landmarks is None or result.pose_world_landmarks is None:
        return None
    image_points = np.array([(left + p.x * size - 0.5, top + p.y * size - 0.5) for p in result.pose_landmarks.landmark])
    world = np.array([(p.x, p.y, p.z) for p in result.pose_world_landmarks.landmark])
    return image_points, world


def earlier_body_depth(points, world, pixels_per_metre, shape):
    """``relief.canvas.body_depth`` as it was: each capsule on full coordinate grids."""
    depth = np.full(shape, -np.inf)
    for a, b, radius in body_capsules(points, world, pixels_per_metre):
        box = capsule_box(a, b, radius, shape)
        if box is not None:
            y, x = np.mgrid[box[0]:box[1], box[2]:box[3]].astype(np.float64)
            inside, surface = capsule_surface(x, y, a, b, radius)
            patch = depth[box[0]:box[1], box[2]:box[3]]
            np.maximum(patch, np.where(inside, surface, -np.inf), out=patch)
    covered = np.isfinite(depth)
    return np.where(covered, depth, 0.0).astype(np.float32), covered


def earlier_paint_out(work, found):
    """``relief.persons.paint_out`` as it was: the fill by boolean indexing."""
    if not found.any():
        return work
    background = ~grown(found, 2)
    fill = median_colour(work[background]) if background.any() else np.array([127, 127, 127])
    painted = work.copy()
    painted[grown(found, 6)] = fill.astype(np.uint8)
    return painted


def earlier_outline_box(self):
    """``Person.outline_box`` as it was: from every pixel's coordinates."""
    rows, cols = np.nonzero(self.probability > 0.5)
    return (int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1) if len(rows) else None


def earlier_close_ups(probability, labels, faces, bodies, box_iou_at_least=persons_module.EXPLAINING_BOX_IOU,
                      face_ok=lambda face: True):
    """``PersonSegmenter._add_close_ups`` as it was: each region on the whole frame."""
    from scipy.ndimage import find_objects, label

    p = persons_module
    regions, _ = label((probability > 0.5) & (labels == 0))
    added = np.zeros(labels.shape, bool)
    next_id = int(labels.max()) + 1
    rows, cols = labels.shape
    centres = [(min(rows - 1, int((y0 + y1) / 2)), min(cols - 1, int((x0 + x1) / 2))) for x0, y0, x1, y1 in faces]
    near_found = grown(labels > 0, max(2, round(p.NEAR_SHARE * max(rows, cols))))
    sure = [box for box, score in bodies if score >= p.CLOSE_UP_SCORE]
    for index, (rows_slice, cols_slice) in enumerate(find_objects(regions), start=1):
        region = regions == index
        if region.mean() < p.CLOSE_UP_SHARE or probability[region].mean() < p.CLOSE_UP_CONFIDENCE or next_id >= 255:
            continue
        box = (cols_slice.start, rows_slice.start, cols_slice.stop, rows_slice.stop)
        has_face = any(region[max(0, r), max(0, c)] and face_ok(face) for (r, c), face in zip(centres, faces))
        if has_face or (not (region & near_found).any()
                        and any(p.box_iou(box, body) >= box_iou_at_least for body in sure)):
            labels[region] = next_id
            added |= region
            next_id += 1
    return added


EARLIER = ((canvas_module.BodyPoser, "skeleton", earlier_skeleton),
           (canvas_module.BodyPoser, "_skeleton_in", earlier_skeleton_in),
           (canvas_module, "body_depth", earlier_body_depth), (persons_module, "paint_out", earlier_paint_out),
           (persons_module.Person, "outline_box", earlier_outline_box),
           (persons_module.PersonSegmenter, "_add_close_ups", staticmethod(earlier_close_ups)))


@contextlib.contextmanager
def earlier_steps():
    """The earlier steps in place of the new ones, for the length of the block."""
    new = [(owner, name, owner.__dict__[name]) for owner, name, _ in EARLIER]
    for owner, name, step in EARLIER:
        setattr(owner, name, step)
    try:
        yield
    finally:
        for owner, name, step in new:
            setattr(owner, name, step)


def photos() -> dict[str, np.ndarray]:
    """The benchmark's photos as float RGB in [0, 1]."""
    portrait = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    found = {"portrait 873x1024": portrait.resize((873, 1024), Image.Resampling.LANCZOS)}
    if (OPENCV / "basketball1.png").exists():
        found["basketball1"] = Image.open(OPENCV / "basketball1.png").convert("RGB")
    if (OPENCV / "vtest.avi").exists():
        import cv2

        video = cv2.VideoCapture(str(OPENCV / "vtest.avi"))
        video.set(cv2.CAP_PROP_POS_FRAMES, 700)
        ok, frame = video.read()
        if ok:
            found["vtest frame 700"] = Image.fromarray(frame[..., ::-1])
    return {name: np.asarray(image, np.float32) / 255.0 for name, image in found.items()}


def main() -> None:
    segmenter, poser = PersonSegmenter(), BodyPoser()
    for name, rgb in photos().items():
        instances = segmenter.instances(rgb)

        def masks_earlier():
            with earlier_steps():
                return segmenter.instances(rgb)

        def canvas_earlier():
            with earlier_steps():
                return poser.canvas(rgb, instances, side=1024)

        masks, made = alternating({"earlier": masks_earlier, "new": lambda: segmenter.instances(rgb)}, repeats=7)
        bodies, drawn = alternating({"earlier": canvas_earlier, "new": lambda: poser.canvas(rgb, instances, side=1024)},
                                    repeats=7)
        same_masks = np.array_equal(made["earlier"], made["new"])
        same_canvas = all(np.array_equal(getattr(drawn["earlier"], field), getattr(drawn["new"], field))
                          for field in ("depth", "covered")) and drawn["earlier"].order == drawn["new"].order
        print(f"{name}, {int(instances.max())} persons: masks {1000 * masks['earlier']:.0f} -> "
              f"{1000 * masks['new']:.0f} ms (ratio {masks['new'] / masks['earlier']:.3f}, identical: {same_masks}); "
              f"body canvas {1000 * bodies['earlier']:.0f} -> {1000 * bodies['new']:.0f} ms "
              f"(ratio {bodies['new'] / bodies['earlier']:.3f}, identical: {same_canvas})")


if __name__ == "__main__":
    main()
