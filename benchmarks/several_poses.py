"""mediapipe's multi-person pose landmarker, offline, as a measured alternative to the
one-person pose model the person masks use (``benchmarks/masks.py --methods several``).

The Tasks API's ``PoseLandmarker`` finds several persons per call, but its model bundle is
a download. mediapipe 0.10.21's wheel holds the pair of networks its one-person legacy
graph runs (the pose detector and the full landmark model) without the TFLite metadata
that tells the Tasks API how to scale the input; :func:`pose_bundle` writes it in with
mediapipe's own metadata writer and zips the two as the bundle. With one person asked it
gives the legacy graph's landmarks within 0.1% of the image and the same segmentation (the
example portrait, messi5, basketball1). Making the bundle takes about a second.

Measured (docs/benchmarks.md): it finds no more persons than one call per candidate, so
the project does not use it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from relief.detectors import Detectors, Pose, load_mediapipe
from relief.logs import third_party_quiet

MAX_POSES = 8
# The input ranges of the legacy graphs' ImageToTensor steps: the detector [-1, 1], the
# landmark model [0, 1].
POSE_MODELS = {"pose_detector.tflite": ("pose_detection/pose_detection.tflite", 127.5, 127.5),
               "pose_landmarks_detector.tflite": ("pose_landmark/pose_landmark_full.tflite", 0.0, 255.0)}


def pose_bundle(models: dict = POSE_MODELS) -> bytes:
    """The pose landmarker's model bundle (a zip of the two models with input metadata)."""
    from mediapipe.tasks.python.metadata.metadata_writers import metadata_writer
    from mediapipe.tasks.python.metadata.metadata_writers.model_asset_bundle_utils import AlignZipFile

    modules = Path(load_mediapipe().__file__).parent / "modules"
    buffer = io.BytesIO()
    with AlignZipFile(buffer, mode="w", alignment=4) as bundle:
        for name, (path, mean, std) in models.items():
            writer = metadata_writer.MetadataWriter.create(bytearray((modules / path).read_bytes()))
            writer.add_general_info(name, "mediapipe 0.10.21 wheel's " + path)
            writer.add_image_input(norm_mean=[mean], norm_std=[std])
            model, _ = writer.populate()
            bundle.writestr(name, bytes(model))
    return buffer.getvalue()


class SeveralPosesDetectors(Detectors):
    """The project's detectors with the pose model replaced by the multi-person landmarker."""

    def __init__(self, *, verbose: bool = False, most: int = MAX_POSES):
        super().__init__(verbose=verbose)
        from mediapipe.tasks.python import BaseOptions, vision

        options = vision.PoseLandmarkerOptions(base_options=BaseOptions(model_asset_buffer=pose_bundle()),
                                               running_mode=vision.RunningMode.IMAGE, num_poses=most,
                                               output_segmentation_masks=True)
        with third_party_quiet(verbose):
            self._landmarker = vision.PoseLandmarker.create_from_options(options)

    def poses(self, image: np.ndarray) -> list[Pose]:
        mp = load_mediapipe()
        rows, cols = image.shape[:2]
        image = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(image))
        with third_party_quiet(self.verbose):
            found = self._landmarker.detect(image)
        return [Pose(np.array([(p.x * cols, p.y * rows, p.visibility) for p in landmarks]),
                     np.array([(p.x, p.y, p.z) for p in world]),
                     np.asarray(mask.numpy_view(), np.float32).reshape(rows, cols))
                for landmarks, world, mask in zip(found.pose_landmarks, found.pose_world_landmarks,
                                                  found.segmentation_masks or [])]
