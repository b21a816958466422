"""Pose sampling for anny bodies within joint limits (pure numpy; no body model needed).

A pose is a dict ``bone label -> [rx, ry, rz]`` of rotations in degrees about anny's
world-aligned axes (the body faces -Y, its left side is +X, Z is up), applied as
``Rz @ Ry @ Rx``. With those axes: -X on ``upperleg01`` swings the leg forward, +X on
``lowerleg01`` bends the knee, -X on ``upperarm01`` swings the arm forward, -Y raises the
left arm sideways (+Y the right one), -X on ``lowerarm01`` bends the elbow. Every sampled
angle is clipped to :data:`JOINT_LIMITS`; the body module rejects self-intersecting poses.
"""

from __future__ import annotations

import numpy as np

# (min, max) degrees per axis (x, y, z); ".S" stands for both sides, mirrored on y and z
# for the right side so that one table serves both.
JOINT_LIMITS = {
    "spine03": ((-30, 25), (-15, 15), (-25, 25)),
    "spine01": ((-20, 15), (-10, 10), (-20, 20)),
    "neck01": ((-30, 30), (-20, 20), (-45, 45)),
    "head": ((-25, 25), (-15, 15), (-30, 30)),
    "upperleg01.S": ((-110, 35), (-20, 40), (-30, 30)),
    "lowerleg01.S": ((0, 135), (0, 0), (-10, 10)),
    "foot.S": ((-30, 30), (-10, 10), (-15, 15)),
    "upperarm01.S": ((-150, 50), (-110, 40), (-80, 70)),
    "lowerarm01.S": ((-145, 0), (-10, 10), (-40, 40)),
    "wrist.S": ((-50, 50), (-30, 30), (-40, 40)),
}
FINGERS = [f"finger{f}-{k}" for f in range(2, 6) for k in (1, 2, 3)]
POSE_FAMILIES = ("standing", "walking", "gesturing", "reaching", "crouching")


def sample_pose(rng: np.random.Generator, family: str) -> dict[str, list[float]]:
    """One pose of a family: ``{bone: [rx, ry, rz]}`` in degrees, within the joint limits."""
    if family not in POSE_FAMILIES:
        raise ValueError(f"unknown pose family {family!r}; choose from {', '.join(POSE_FAMILIES)}")
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    pose: dict[str, list[float]] = {}
    # A relaxed base for every family: arms hang near the body (the rest pose holds them
    # out at about 45 degrees), small spine, neck and head motion.
    for side, sign in (("L", 1.0), ("R", -1.0)):
        pose[f"upperarm01.{side}"] = [u(-15, 15), sign * u(20, 40), sign * u(-10, 10)]
        pose[f"lowerarm01.{side}"] = [u(-40, -5), 0.0, u(-10, 10)]
        pose[f"wrist.{side}"] = [u(-20, 20), u(-10, 10), u(-15, 15)]
        pose[f"upperleg01.{side}"] = [u(-8, 8), sign * u(-4, 6), u(-8, 8)]
        pose[f"lowerleg01.{side}"] = [u(0, 8), 0.0, 0.0]
        curl = u(0, 50)
        for finger in FINGERS:
            pose[f"{finger}.{side}"] = [curl * u(0.6, 1.0), 0.0, 0.0]
    pose["spine03"] = [u(-8, 8), u(-5, 5), u(-10, 10)]
    pose["neck01"] = [u(-10, 15), u(-8, 8), u(-25, 25)]
    pose["head"] = [u(-10, 10), u(-8, 8), u(-15, 15)]

    first, second = ("L", "R") if rng.random() < 0.5 else ("R", "L")
    sign = {"L": 1.0, "R": -1.0}
    if family == "walking":
        stride = u(15, 35)
        pose[f"upperleg01.{first}"][0] = -stride
        pose[f"upperleg01.{second}"][0] = stride * u(0.4, 0.8)
        pose[f"lowerleg01.{first}"][0] = u(5, 25)
        pose[f"lowerleg01.{second}"][0] = u(15, 45)
        pose[f"upperarm01.{first}"][0] = stride * u(0.5, 1.0)
        pose[f"upperarm01.{second}"][0] = -stride * u(0.5, 1.0)
        pose["spine03"][2] = u(-10, 10)
    elif family == "gesturing":
        for side in (first,) if rng.random() < 0.6 else (first, second):
            pose[f"upperarm01.{side}"] = [u(-90, -20), sign[side] * u(-40, 30), sign[side] * u(-50, 30)]
            pose[f"lowerarm01.{side}"] = [u(-120, -40), 0.0, u(-30, 30)]
    elif family == "reaching":
        pose[f"upperarm01.{first}"] = [u(-150, -60), sign[first] * u(-40, 20), sign[first] * u(-40, 40)]
        pose[f"lowerarm01.{first}"] = [u(-30, 0), 0.0, u(-20, 20)]
        if rng.random() < 0.4:  # the other arm across the body
            pose[f"upperarm01.{second}"] = [u(-70, -30), sign[second] * u(10, 40), sign[second] * u(30, 65)]
            pose[f"lowerarm01.{second}"] = [u(-110, -60), 0.0, u(-20, 20)]
        pose["spine03"][0] = u(-20, 5)
    elif family == "crouching":
        depth = u(50, 100)
        for side in ("L", "R"):
            pose[f"upperleg01.{side}"] = [-depth * u(0.8, 1.1), sign[side] * u(0, 20), u(-10, 10)]
            pose[f"lowerleg01.{side}"] = [depth * u(1.1, 1.35), 0.0, 0.0]
            pose[f"foot.{side}"] = [u(-25, 5), 0.0, 0.0]
        pose["spine03"][0] = u(-25, 0)
        for side in ("L", "R"):
            if rng.random() < 0.5:  # arms forward onto the knees or out for balance
                pose[f"upperarm01.{side}"] = [u(-80, -30), sign[side] * u(0, 30), sign[side] * u(-20, 20)]
                pose[f"lowerarm01.{side}"] = [u(-80, -10), 0.0, 0.0]
    return clip_to_limits(pose)


def clip_to_limits(pose: dict[str, list[float]]) -> dict[str, list[float]]:
    """Clip every angle to :data:`JOINT_LIMITS` (mirrored for the right side)."""
    clipped = {}
    for bone, angles in pose.items():
        limits = _limits_for(bone)
        if limits is None:
            clipped[bone] = [round(float(a), 4) for a in angles]
            continue
        out = []
        for axis, (angle, (lo, hi)) in enumerate(zip(angles, limits)):
            if bone.endswith(".R") and axis > 0:  # mirror y and z across the body's midplane
                lo, hi = -hi, -lo
            out.append(round(float(np.clip(angle, lo, hi)), 4))
        clipped[bone] = out
    return clipped


def _limits_for(bone: str):
    if bone in JOINT_LIMITS:
        return JOINT_LIMITS[bone]
    if bone.endswith((".L", ".R")):
        return JOINT_LIMITS.get(bone[:-2] + ".S")
    return None
