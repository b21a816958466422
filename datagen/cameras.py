"""Camera placement in numpy: a view's :class:`Shot` and the persons' geometry -> a :class:`Camera`.

Conventions (shared with :mod:`datagen.blender`, which only copies these matrices into
Blender): ``cam_to_world`` uses OpenCV camera axes (x right, y down, z forward); Blender's
camera looks down its own -Z with +Y up, i.e. ``blender = cam_to_world @ diag(1, -1, -1, 1)``.
K has the top-left pixel centre at (0, 0) and a horizontal sensor fit. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from datagen.scene import Camera, Scene, Shot

WORLD_UP = np.array([0.0, 0.0, 1.0])


def bounding_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (the bounding box's centre) and radius of ``(N, 3)`` points, metres."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre = (low + high) / 2
    return centre, float(np.linalg.norm(points - centre, axis=1).max())


def intrinsics(focal_mm: float, sensor_mm: float, resolution: int) -> np.ndarray:
    """3x3 OpenCV K of a square image with horizontal sensor fit."""
    f = focal_mm / sensor_mm * resolution
    c = resolution / 2 - 0.5
    return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])


def look_at(position: np.ndarray, target: np.ndarray, roll_deg: float = 0.0) -> np.ndarray:
    """4x4 camera-to-world (OpenCV axes) of a camera at ``position`` looking at ``target``.

    The image's up direction is the world's +Z projected into the image plane, then the
    camera is rolled by ``roll_deg`` about its viewing axis (positive turns the picture's
    content clockwise, as Blender's local Z rotation does).
    """
    forward = target - position
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, WORLD_UP)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down: any right will do
        right = np.array([1.0, 0.0, 0.0])
    right = right / np.linalg.norm(right)
    up = np.cross(right, forward)
    roll = math.radians(roll_deg)
    # Blender's local Z roll turns the camera's x and y axes about its -forward axis.
    x_axis = math.cos(roll) * right + math.sin(roll) * up
    y_up = -math.sin(roll) * right + math.cos(roll) * up
    matrix = np.eye(4)
    matrix[:3, 0], matrix[:3, 1], matrix[:3, 2], matrix[:3, 3] = x_axis, -y_up, forward, position
    return matrix


def place_camera(shot: Shot, centre: np.ndarray, radius: float, resolution: int) -> Camera:
    """The camera of one shot around a bounding sphere; see :class:`datagen.scene.Shot`."""
    half_fov = math.atan(shot.sensor_mm / 2 / shot.focal_mm)
    distance = radius * shot.margin / math.sin(half_fov)
    az, el = math.radians(shot.azimuth_deg), math.radians(shot.elevation_deg)
    target = centre + np.array(shot.look_at_jitter) * radius
    position = target + distance * np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    position[2] = max(position[2], shot.min_height_m)
    return Camera(resolution=resolution, focal_mm=shot.focal_mm, sensor_mm=shot.sensor_mm,
                  K=_tuples(intrinsics(shot.focal_mm, shot.sensor_mm, resolution)),
                  cam_to_world=_tuples(look_at(position, target, shot.roll_deg)), clip_m=shot.clip_m,
                  fstop=shot.fstop, focus_m=float(np.linalg.norm(target - position)) if shot.fstop else None,
                  shake_deg=shot.shake_deg, shutter=shot.shutter)


def framed_points(shot: Shot, persons: list) -> np.ndarray:
    """The vertices a shot frames: of each subject, those between ``cut`` of its head's height
    and a little above the head (z = 0 is the ground; raised hands above it do not count)."""
    parts = []
    for index in shot.subjects:
        points, top = persons[index].vertices, persons[index].head_top_m
        keep = (points[:, 2] >= shot.cut * top) & (points[:, 2] <= top + 0.08)
        parts.append(points[keep] if keep.any() else points)
    return np.concatenate(parts)


def frame_views(scene: Scene, persons: list[np.ndarray], resolution: int) -> Scene:
    """The scene with every view's camera placed around what its shot frames.

    Args:
        scene: a sampled scene (cameras not yet placed).
        persons: in the scene's order, objects with ``vertices`` (``(N, 3)`` posed, metres)
            and ``head_top_m`` (the top of the head), such as :class:`datagen.bodies.PersonMesh`.
        resolution: image side, pixels.
    """
    views = []
    for view in scene.views:
        centre, radius = bounding_sphere(framed_points(view.shot, persons))
        views.append(replace(view, camera=place_camera(view.shot, centre, radius, resolution)))
    return scene.with_views(tuple(views))


def _tuples(matrix: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in matrix)
