"""Person boxes from NanoDet, a COCO object detector trained on real photos (torch).

The pose model finds one person per call and its own detector misses small, crowded and
cut persons; OpenCV's HOG finds upright pedestrians only. NanoDet (RangiLyu, Apache-2.0;
the TensorFlow.js conversion in ``relief/models/person-detector``, see
``relief/models/THIRD_PARTY.md``) sees COCO's persons: small, side-on, partly hidden, in
groups. Its person boxes become candidates for the pose model (:mod:`relief.detectors`),
which still has to explain each one before it is a person.

The network: a 416x416 input (the photo squeezed to it, BGR, normalised by ImageNet's
means and deviations in 8-bit units), three levels of cells (strides 8, 16, 32) with 80
class probabilities each and a box as four distances (left, top, right, bottom) from the
cell's corner, each a distribution over 11 bins of one stride (Generalized Focal Loss's
integral regression). Boxes over ``PERSON_SCORE`` are kept after non-maximum suppression,
from cells where no other class rivals the person (``RIVAL_SHARE``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from relief.core.resample import resize_image

MODEL_FILE = Path(__file__).parent / "models" / "person-detector" / "nanodet.json"
INPUT_SIDE = 416
MEAN_BGR = np.array([103.53, 116.28, 123.675], np.float32)
STD_BGR = np.array([57.375, 57.12, 58.395], np.float32)
# (stride, class probabilities output, box distributions output) per level.
LEVELS = ((8, "Identity", "Identity_3"), (16, "Identity_1", "Identity_4"), (32, "Identity_2", "Identity_5"))
BINS = 11
PERSON = 0  # COCO's first class
# Person probability kept as a candidate: the pose model refuses what is not a body, so a
# low threshold costs pose calls, not false persons (0.3 keeps the pedestrians of OpenCV's
# video, 0.5 loses a third of them).
PERSON_SCORE = 0.3
# Down to this probability a NanoDet box vouches for a person the pose model found (the rule
# of relief.persons.explained): on the masks benchmark's real backgrounds it refused 2 false
# persons of 5 and no true one.
VERIFY_SCORE = 0.1
NMS_IOU = 0.5
# A cell whose strongest rival class (a dog, a banana) has this share of its person
# probability or more is not a person's: NanoDet saw a person at 0.59 in scikit-image's cat
# (a dog at 0.31 in the same cell) and at 0.31 in a baboon's face (a banana at 0.19), each of
# which became a person; on the persons of the real photos the strongest other class stayed
# under a quarter of the person's.
RIVAL_SHARE = 0.4
# COCO's classes that a person wears, carries, rides, sits on or sits at overlap the person
# in its training photos, so in a person's cell they are no evidence against one (a rider's
# motorcycle, a diner's table, a tie): bicycle, motorcycle, bench, horse, backpack, umbrella,
# handbag, tie, suitcase, the sports gear (frisbee to tennis racket), chair, couch, bed, dining
# table and cell phone. Every other class is a rival.
WITH_PERSONS = (1, 3, 13, 17, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 56, 57, 59, 60, 67)
RIVALS = [k for k in range(80) if k != PERSON and k not in WITH_PERSONS]


class PersonDetector:
    """NanoDet's person boxes; loaded once (0.1 s), about 0.1 s a photo on 2 cores."""

    def __init__(self, model_file: str | Path = MODEL_FILE):
        from relief.graph_model import GraphModel

        self.model = GraphModel(model_file)
        self.input = next(iter(self.model.signature["inputs"])).partition(":")[0]

    def boxes(self, rgb: np.ndarray, min_score: float = PERSON_SCORE) -> list[tuple[tuple[float, float, float, float],
                                                                                 float]]:
        """Persons over ``min_score`` in an 8-bit (or [0, 1] float) ``(H, W, 3)`` RGB photo:
        ``((x0, y0, x1, y1), score)`` in the photo's pixels, the surest first."""
        import torch

        rows, cols = rgb.shape[:2]
        image = np.asarray(rgb, np.float32) * (255.0 if rgb.dtype != np.uint8 and rgb.max() <= 1.0 else 1.0)
        image = resize_image(image, (INPUT_SIDE, INPUT_SIDE), method="box" if max(rows, cols) > INPUT_SIDE
                             else "bilinear")
        normalised = (image[..., ::-1] - MEAN_BGR) / STD_BGR
        x = torch.from_numpy(np.ascontiguousarray(normalised.transpose(2, 0, 1)[None]))
        with torch.inference_mode():
            outputs = self.model.run({self.input: x}, [name for level in LEVELS for name in level[1:]])
        found, scores = [], []
        for index, (stride, _, _) in enumerate(LEVELS):
            classes = outputs[2 * index][0].numpy()
            probability = classes[:, PERSON]
            rival = classes[:, RIVALS].max(axis=1)
            keep = np.flatnonzero((probability > min_score) & (rival < RIVAL_SHARE * probability))
            if not len(keep):
                continue
            logits = outputs[2 * index + 1][0].numpy()[keep].reshape(len(keep), 4, BINS)
            weights = np.exp(logits - logits.max(axis=2, keepdims=True))
            distance = (weights / weights.sum(axis=2, keepdims=True) @ np.arange(BINS, dtype=np.float32)) * stride
            cells = INPUT_SIDE // stride
            cx, cy = (keep % cells) * stride, (keep // cells) * stride
            found.append(np.stack([cx - distance[:, 0], cy - distance[:, 1], cx + distance[:, 2],
                                   cy + distance[:, 3]], axis=1))
            scores.append(probability[keep])
        if not found:
            return []
        boxes = np.concatenate(found) * np.array([cols, rows, cols, rows], np.float32) / INPUT_SIDE
        scores = np.concatenate(scores)
        kept = _suppress(boxes, scores, NMS_IOU)
        return [(tuple(float(v) for v in boxes[k]), float(scores[k])) for k in kept]


def _suppress(boxes: np.ndarray, scores: np.ndarray, iou: float) -> list[int]:
    """Greedy non-maximum suppression: indices of the kept boxes, surest first."""
    order = list(np.argsort(-scores))
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    kept = []
    while order:
        best = order.pop(0)
        kept.append(int(best))
        rest = np.array(order, dtype=np.int64)
        if not len(rest):
            break
        w = np.clip(np.minimum(boxes[best, 2], boxes[rest, 2]) - np.maximum(boxes[best, 0], boxes[rest, 0]), 0, None)
        h = np.clip(np.minimum(boxes[best, 3], boxes[rest, 3]) - np.maximum(boxes[best, 1], boxes[rest, 1]), 0, None)
        overlap = w * h / (area[best] + area[rest] - w * h + 1e-9)
        order = [int(k) for k, o in zip(rest, overlap) if o <= iou]
    return kept
