"""Dressing a posed anny body: garments, hair, beard, brows, lips and headwear as meshes (numpy).

Input: a :class:`datagen.scene.Person`, the body's rest and posed vertices (anny-full, 19,158),
its face groups and each vertex's strongest skinning bone, and the head bone's rest-to-posed
transform. Output: part name -> ``(vertices (N, 3) float32, faces (F, 3) int32)`` in the
posed frame; part names are material names of the person. Geometry rules live in
:mod:`datagen.garments`; every number comes from the person's description.

Rest-pose facts used (anny's A-pose: metres, Z up, the face towards -Y, centred near the
pelvis): joints are the centroids of base.obj's ``joint-*`` groups.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.garments import (
    Shell,
    band,
    boundary_distance,
    cut_shell,
    displaced,
    drape_folds,
    hair_mass,
    ring_folds,
    ring_level,
    smooth,
    subdivide,
    vertex_normals,
    wrinkles,
)
from datagen.scene import Garment, Hair, Person

TORSO = ("spine04", "spine03", "spine02", "spine01", "clavicle", "shoulder01")
PELVIS = ("root", "spine05", "pelvis")
SLEEVES = {"none": (), "short": ("upperarm01", "upperarm02"), "elbow": ("upperarm01", "upperarm02", "lowerarm01"),
           "long": ("upperarm01", "upperarm02", "lowerarm01", "lowerarm02")}
LEGS = {"shorts": ("upperleg01", "upperleg02"), "capri": ("upperleg01", "upperleg02", "lowerleg01"),
        "long": ("upperleg01", "upperleg02", "lowerleg01", "lowerleg02")}
FEET = ("foot", "toe")
SKIRT_OFFSET_M = 0.012  # the skirt proxy hangs over the top's hem; further out than the top
SHOE_EASE_M = 0.004
HAIR_BASE_M = 0.003
LASH_GROUPS = ("helper-l-eyelashes-1", "helper-l-eyelashes-2", "helper-r-eyelashes-1", "helper-r-eyelashes-2")
LASH_LINE_M = 0.0025  # skin this near the lash cards is the lash line
# Brows, and beards and close-cropped hair, reach their height this far in from their edge.
BROW_RISE_M = 0.003
EDGE_RISE_M = 0.01
HEADWEAR_OVER_SKIN_M = 0.016  # headwear over the scalp: the hair proxy's own lift plus a margin
HEADWEAR_RIM_M = 0.02  # headwear comes down to the skin over this much of its rim
# Hair at least this thick becomes one closed mass (:func:`datagen.garments.hair_mass`).
MASS_MIN_THICKNESS_M = 0.007


@dataclass
class Topology:
    """The fixed facts of anny-full: face groups, bone family per vertex, and joint vertices."""

    groups: dict[str, np.ndarray]
    bone_family: np.ndarray  # (V,) str: "upperarm01", "toe", "spine03", ...

    def joint(self, rest: np.ndarray, name: str) -> np.ndarray:
        return rest[np.unique(self.groups[f"joint-{name}"])].mean(axis=0)


def dress(spec: Person, pose: dict, rest: np.ndarray, posed: np.ndarray, topology: Topology,
          head: np.ndarray, hands: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every part of a dressed person; see the module doc. ``head`` and ``hands`` (``L``, ``R``)
    are the 4x4 rest-to-posed transforms of the head and wrist bones."""
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}

    def add(name, vertices, faces):
        if len(faces):
            parts.setdefault(name, []).append((np.asarray(vertices, np.float32), np.asarray(faces, np.int32)))

    skin_faces, lips, brows, beard = _face_regions(spec.hair, rest, topology)
    # The lash line: the eyelids' skin along anny's eyelash helpers, coloured like lashes
    # (colour only; the lash cards themselves would stand out of the depth as spikes).
    lashes = np.concatenate([topology.groups[g] for g in LASH_GROUPS if g in topology.groups])
    if len(lashes):
        from scipy.spatial import cKDTree

        near = cKDTree(rest[np.unique(lashes)]).query(rest[skin_faces].mean(axis=1))[0] < LASH_LINE_M
        add("lashline", *_compact(posed, skin_faces[near]))
        skin_faces = skin_faces[~near]
    add("skin", *_compact(posed, skin_faces))
    add("lips", *_compact(posed, lips))
    for name, (vertices, faces) in _eye_parts(rest, posed, topology).items():
        add(name, vertices, faces)
    # The mouth's inside shows when it opens (recipe v3's expressions): anny's teeth and tongue.
    for name, groups in (("teeth", ("helper-upper-teeth", "helper-lower-teeth")), ("tongue", ("helper-tongue",))):
        faces = np.concatenate([topology.groups[g] for g in groups if g in topology.groups])
        if len(faces):
            add(name, *_compact(posed, faces))
    # Brows and beards rise from the skin at their edges (no wall for the height target to
    # keep as a step): full height from a few millimetres (brows) or a centimetre (beards) in.
    if len(brows):
        shell = subdivide(cut_shell(rest, posed, brows))
        rise = 1.0 - band(boundary_distance(shell, limit=0.01), BROW_RISE_M)
        add("brows", displaced(shell, np.maximum(0.0012 * rise, 0.0002)), shell.faces)
    if spec.hair.beard_m > 0 and len(beard):
        shell = subdivide(cut_shell(rest, posed, beard))
        rng = np.random.default_rng(spec.hair.seed)
        # A little unevenness (at 0.3 and 8-20 mm the beard was a heap of cotton balls).
        offset = spec.hair.beard_m * (1 + 0.1 * wrinkles(shell.rest, rng, wavelength=(0.005, 0.012)))
        rise = 1.0 - band(boundary_distance(shell, limit=0.05), EDGE_RISE_M)
        add("beard", displaced(shell, np.maximum(offset * rise, 0.0005)), shell.faces)
    for name, (vertices, faces) in _garment_parts(spec, pose, rest, posed, topology).items():
        add(name, vertices, faces)
    for name, (vertices, faces) in _head_parts(spec.hair, rest, posed, topology, head).items():
        add(name, vertices, faces)
    if spec.hair.held != "none":
        side = spec.hair.held_side
        vertices, faces = _held(spec.hair.held, topology.joint(rest, f"{side.lower()}-hand"), side)
        transform = hands[side]
        add("held", vertices @ transform[:3, :3].T + transform[:3, 3], faces)
    return {name: _join(pieces) for name, pieces in parts.items()}


def _compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    shell = cut_shell(vertices, vertices, faces)
    return shell.posed, shell.faces


# The iris and the pupil: cones around each eye's forward axis (rest pose: the body faces -y),
# half-angles in degrees; an adult iris is about 12 mm across on a 24 mm eyeball.
IRIS_DEG, PUPIL_DEG = 32.0, 12.0


def _eye_parts(rest: np.ndarray, posed: np.ndarray, topology: Topology) -> dict:
    """Each eyeball split into sclera (``eyes``), ``iris`` and ``pupil`` faces (subdivided,
    so that the iris is round), posed with the eyes."""
    out: dict[str, list] = {"eyes": [], "iris": [], "pupil": []}
    for side in ("l", "r"):
        shell = subdivide(cut_shell(rest, posed, topology.groups[f"helper-{side}-eye"]), 2)
        centre = shell.rest.mean(axis=0)
        direction = shell.rest[shell.faces].mean(axis=1) - centre
        cosine = -direction[:, 1] / np.maximum(np.linalg.norm(direction, axis=1), 1e-9)
        pupil = cosine > np.cos(np.radians(PUPIL_DEG))
        iris = (cosine > np.cos(np.radians(IRIS_DEG))) & ~pupil
        for name, chosen in (("eyes", ~(iris | pupil)), ("iris", iris), ("pupil", pupil)):
            out[name].append(_compact(shell.posed, shell.faces[chosen]))
    return {name: _join(pieces) for name, pieces in out.items()}


def _face_regions(hair: Hair, rest: np.ndarray, topology: Topology):
    """Skin faces less the lips; lip, eyebrow and beard faces of the skin (rest-pose regions)."""
    body = topology.groups["body"]
    centroid = rest[body].mean(axis=1)
    mouth = topology.joint(rest, "mouth")
    eyes = [topology.joint(rest, "l-eye"), topology.joint(rest, "r-eye")]
    head_faces = np.isin(topology.bone_family[body[:, 0]], ["head"])
    front = centroid[:, 1] < mouth[1] + 0.012
    d_mouth = centroid - mouth
    lips = head_faces & front & ((d_mouth[:, 0] / 0.026) ** 2 + (d_mouth[:, 2] / 0.011) ** 2 < 1)
    brows = np.zeros(len(body), bool)
    for eye in eyes:
        d = centroid - (eye + np.array([0.0, -0.012, 0.024]))
        brows |= head_faces & front & ((d[:, 0] / 0.024) ** 2 + (d[:, 2] / 0.0055) ** 2 < 1)
    chin = rest[np.unique(body[head_faces])][:, 2].min()
    ears = (eyes[0][2] + eyes[1][2]) / 2 - 0.03
    # A beard follows the jaw: below the mouth, and up the cheeks beside it to the cheekbones;
    # it leaves the lips, the nose and the skin between them free (v2's covered the mouth and
    # nose like a muzzle).
    below_mouth = d_mouth[:, 2] < -0.012
    cheeks = (np.abs(d_mouth[:, 0]) > 0.035) & (d_mouth[:, 2] < 0.03)
    beard = (head_faces & (centroid[:, 2] < ears) & (centroid[:, 2] > chin - 0.01)
             & (centroid[:, 1] < mouth[1] + 0.07) & ~lips & (np.linalg.norm(d_mouth, axis=1) > 0.012)
             & (below_mouth | cheeks))
    return body[~lips], body[lips], body[brows], body[beard]


def _family_mask(topology: Topology, faces: np.ndarray, families) -> np.ndarray:
    return np.isin(topology.bone_family[faces[:, 0]], list(families))


def _garment_parts(spec: Person, pose: dict, rest: np.ndarray, posed: np.ndarray, topology: Topology) -> dict:
    tights, skirt = topology.groups["helper-tights"], topology.groups["helper-skirt"]
    hip = (topology.joint(rest, "l-upper-leg") + topology.joint(rest, "r-upper-leg")) / 2
    ankle = (topology.joint(rest, "l-ankle") + topology.joint(rest, "r-ankle")) / 2
    shoulder_z = (topology.joint(rest, "l-shoulder")[2] + topology.joint(rest, "r-shoulder")[2]) / 2
    joints = {
        "elbow": [
            (topology.joint(rest, f"{s}-elbow"), topology.joint(rest, f"{s}-hand"), f"lowerarm01.{s.upper()}")
            for s in "lr"
        ],
        "knee": [
            (topology.joint(rest, f"{s}-knee"), topology.joint(rest, f"{s}-ankle"), f"lowerleg01.{s.upper()}")
            for s in "lr"
        ],
    }
    out = {}
    top, bottom = spec.top, spec.bottom
    # The top reaches 4 cm below the hip joints, over the waistband of what is under it.
    tight_centroid_z = rest[tights].mean(axis=1)[:, 2]
    top_faces = tights[_family_mask(topology, tights, TORSO + SLEEVES[top.sleeves])
                       | (_family_mask(topology, tights, PELVIS) & (tight_centroid_z > hip[2] - 0.04))]
    pieces = [_shape(cut_shell(rest, posed, top_faces), top, pose, joints, hip, ankle, shoulder_z, torso=True)]
    if top.long > 0:
        pieces.append(_skirt(rest, posed, skirt, top, hip, ankle))
    out["top"] = _join(pieces)
    if bottom.legs == "skirt":
        out["bottom"] = _skirt(rest, posed, skirt, bottom, hip, ankle)
    elif bottom.legs != "bare":
        faces = tights[_family_mask(topology, tights, PELVIS + LEGS[bottom.legs])]
        out["bottom"] = _shape(cut_shell(rest, posed, faces), bottom, pose, joints, hip, ankle, shoulder_z, torso=False)
    shoes = cut_shell(rest, posed, tights[_family_mask(topology, tights, FEET)])
    out["shoes"] = (displaced(shoes, np.full(len(shoes.rest), top.base_offset_m + SHOE_EASE_M)), shoes.faces)
    return out


def _shape(shell: Shell, garment: Garment, pose: dict, joints: dict, hip, ankle, shoulder_z, *, torso: bool):
    """Ease, folds and ridges of a top (``torso``) or of trousers; returns posed ``(vertices, faces)``."""
    shell = smooth(subdivide(shell))  # rounds the proxy's facets, which would show in the depth
    rng = np.random.default_rng(garment.seed)
    r = shell.rest
    offset = np.full(len(r), garment.base_offset_m + garment.ease_m)
    if torso:
        centre = np.array([0.0, hip[1], shoulder_z - 0.1])
        on_torso = np.abs(r[:, 0]) < 0.2
        drape = drape_folds(r, centre, np.array([0.0, 0.0, -1.0]), count=garment.drape_count,
                            phase=rng.uniform(0, 2 * np.pi), start=0.05, length=centre[2] - hip[2])
        offset += garment.drape_m * drape * on_torso
        bends = joints["elbow"]
    else:
        bends = joints["knee"]
        for side in (-1, 1):
            leg = (r[:, 0] * side > 0.02)
            top_of_leg = np.array([side * 0.1, hip[1], hip[2]])
            axis = ankle - hip
            along = np.clip(((r - top_of_leg) @ axis) / (axis @ axis), 0, 1)
            offset += leg * garment.flare_m * np.clip((along - 0.45) / 0.55, 0, 1) ** 1.5
            drape = drape_folds(r, top_of_leg, ankle - hip, count=max(3.0, garment.drape_count / 2),
                                phase=rng.uniform(0, 2 * np.pi), start=0.2, length=0.5)
            offset += leg * (garment.drape_m + garment.flare_m * 0.3) * drape
    for joint, end, bone in bends:
        bend = min(1.0, float(np.linalg.norm(pose.get(bone, (0.0, 0.0, 0.0)))) / 90.0)
        near = np.linalg.norm(np.cross(r - joint, (end - joint) / np.linalg.norm(end - joint)), axis=1) < 0.09
        rings = ring_folds(r, joint, end, wavelength=garment.wavelength_m, reach=0.07, phase=rng.uniform(0, 2 * np.pi))
        offset += garment.bend_m * (0.25 + bend) * rings * near
    offset += garment.wrinkle_m * wrinkles(r, rng)
    hem = boundary_distance(shell, limit=0.05)
    offset += garment.hem_m * band(hem, 0.012)
    if garment.collar_m > 0:
        neck = boundary_distance(shell, limit=0.06, where=r[:, 2] > shoulder_z - 0.02)
        offset += garment.collar_m * band(neck, 0.035)
    return displaced(shell, np.maximum(offset, 0.002)), shell.faces


def _skirt(rest, posed, skirt_faces, garment: Garment, hip, ankle):
    """The skirt proxy cut at ``garment.long`` from the hips to the ankles, flared and draped."""
    lowest_z = rest[skirt_faces][:, :, 2].min(axis=1)
    hem_z = ring_level(rest[np.unique(skirt_faces)][:, 2], hip[2] - garment.long * (hip[2] - ankle[2]))
    shell = smooth(subdivide(cut_shell(rest, posed, skirt_faces[lowest_z >= hem_z - 0.001])))
    rng = np.random.default_rng(garment.seed + 1)
    r = shell.rest
    top_z = r[:, 2].max()
    ramp = np.clip((top_z - r[:, 2]) / max(top_z - hem_z, 1e-6), 0, 1)
    drape = drape_folds(r, np.array([0.0, hip[1], top_z]), np.array([0.0, 0.0, -1.0]), count=garment.drape_count,
                        phase=rng.uniform(0, 2 * np.pi), start=0.03, length=top_z - hem_z)
    offset = (
        SKIRT_OFFSET_M + garment.ease_m + garment.flare_m * ramp + (garment.drape_m + 0.3 * garment.flare_m) * drape
    )
    offset += garment.wrinkle_m * wrinkles(r, rng)
    offset += garment.hem_m * band(boundary_distance(shell, limit=0.05, where=r[:, 2] < top_z - 0.05), 0.012)
    return displaced(shell, np.maximum(offset, garment.base_offset_m)), shell.faces


def _join(pieces):
    offset, vs, fs = 0, [], []
    for vertices, faces in pieces:
        vs.append(vertices)
        fs.append(faces + offset)
        offset += len(vertices)
    return np.concatenate(vs), np.concatenate(fs)


def _head_parts(hair: Hair, rest, posed, topology: Topology, head: np.ndarray) -> dict:
    """Hair (cut from the hair proxy, grown, curled, with a ponytail or bun) and headwear."""
    out = {}
    proxy = _hair_proxy(rest, topology)
    z = rest[proxy][:, :, 2].min(axis=1)
    low, high = rest[np.unique(proxy)][:, 2].min(), rest[np.unique(proxy)][:, 2].max()
    crown = topology.joint(rest, "head-2")
    rng = np.random.default_rng(hair.seed)
    if hair.style != "bald":
        keep = z >= ring_level(rest[np.unique(proxy)][:, 2], low + hair.length * (high - low), gap=0.004) - 0.001
        shell = smooth(subdivide(cut_shell(rest, posed, proxy[keep]), 2))
        out["hair"] = _hair_mass(hair, shell, crown, topology, rest, posed, rng)
        if hair.extra != "none":
            back = crown + np.array([0.0, 0.085, -0.04 if hair.extra == "ponytail" else 0.0])
            extra = _ponytail(back, rng) if hair.extra == "ponytail" else _sphere(back, rng.uniform(0.035, 0.05))
            vertices, faces = extra
            vertices = vertices @ head[:3, :3].T + head[:3, 3]
            out["hair"] = _join([out["hair"], (vertices, faces)])
    if hair.headwear != "none":
        out["headwear"] = _headwear(hair, rest, posed, topology, crown, head, rng)
    return out


def _hair_mass(hair: Hair, shell: Shell, crown: np.ndarray, topology: Topology, rest: np.ndarray, posed: np.ndarray,
               rng):
    """The hair as one closed mass around the cut proxy (:func:`datagen.garments.hair_mass`),
    thicker further down (bobs, long hair), curled, and posed with the proxy it grew from."""
    r = shell.rest
    bottom = np.clip((crown[2] - r[:, 2]) / 0.25, 0, 1)
    thickness = HAIR_BASE_M + hair.volume_m * (0.6 + 0.6 * bottom)
    from scipy.spatial import cKDTree

    proxy_points = cKDTree(r)
    if thickness.max() < MASS_MIN_THICKNESS_M:
        # Close-cropped hair lies on the scalp: the head's own skin under the proxy, pushed
        # out (the proxy's cards have gaps; the skin has none).
        body = topology.groups["body"]
        on_head = np.isin(topology.bone_family[body[:, 0]], ["head"])
        under, _ = proxy_points.query(rest[body].mean(axis=1))
        scalp = smooth(subdivide(cut_shell(rest, posed, body[on_head & (under < 0.02)])))
        offset = HAIR_BASE_M + hair.volume_m + hair.curl_m * wrinkles(scalp.rest, rng, waves=10,
                                                                       wavelength=(0.015, 0.04))
        # Rising from the skin at the hairline (the cut follows the body's triangles, whose
        # staircase would otherwise stand as a step in the height target).
        rise = 1.0 - band(boundary_distance(scalp, limit=0.05), EDGE_RISE_M)
        return displaced(scalp, np.maximum(offset * rise, 0.0005)), scalp.faces
    eye = (topology.joint(rest, "l-eye") + topology.joint(rest, "r-eye")) / 2

    def face_opening(points):
        return (points[:, 1] < eye[1] + 0.05) & (points[:, 2] < eye[2] + 0.045) & (np.abs(points[:, 0]) < 0.08)

    # Voxels a third of the thickness (2-4 mm): thin styles stay whole, thick ones stay cheap.
    voxel = float(np.clip(thickness.max() / 3, 0.002, 0.004))
    vertices, faces = hair_mass(r, np.maximum(thickness, 1.5 * voxel), exclude=face_opening, voxel_m=voxel)
    if hair.curl_m > 0:
        vertices = vertices + hair.curl_m * wrinkles(vertices, rng, waves=10, wavelength=(0.015, 0.04))[:, None] \
            * vertex_normals(vertices, faces)
    # Posed with the proxy: each vertex moves as the nearest proxy point does.
    _, nearest = proxy_points.query(vertices)
    return (vertices + shell.posed[nearest] - r[nearest]).astype(np.float32), faces.astype(np.int32)


def _hair_proxy(rest, topology: Topology) -> np.ndarray:
    """anny's hair proxy less the strands that hang over the face (a face opening)."""
    proxy = topology.groups["helper-hair"]
    centre = rest[proxy].mean(axis=1)
    eye = (topology.joint(rest, "l-eye") + topology.joint(rest, "r-eye")) / 2
    over_face = (centre[:, 1] < eye[1] + 0.05) & (centre[:, 2] < eye[2] + 0.045) & (np.abs(centre[:, 0]) < 0.08)
    return proxy[~over_face]


def _headwear(hair: Hair, rest, posed, topology: Topology, crown, head, rng):
    """A cap (crown + front peak), a beanie (lower, ribbed) or a hat (crown + round brim)."""
    # The rim sits on the forehead, just above the brows (a beanie a little lower).
    eye_z = (topology.joint(rest, "l-eye")[2] + topology.joint(rest, "r-eye")[2]) / 2
    rim_z = eye_z + {"cap": 0.038, "beanie": 0.028, "hat": 0.038}[hair.headwear]
    # On the head's own skin above the rim, pushed out over the hair: one closed piece (the
    # hair proxy's cards, which it was cut from before, left gaps that showed as cracks).
    body = topology.groups["body"]
    on_head = topology.bone_family[body[:, 0]] == "head"
    above = rest[body][:, :, 2].min(axis=1) >= rim_z
    shell = smooth(subdivide(cut_shell(rest, posed, body[on_head & above]), 2))
    lift = HAIR_BASE_M + hair.volume_m * 1.3 + hair.curl_m + HEADWEAR_OVER_SKIN_M  # over the hair it covers
    # Down to the skin at the rim over the last 2 cm, so the hair comes out from under it
    # (standing a centimetre above the hair, the rim was a step along the triangles'
    # staircase in the height target).
    rise = 1.0 - band(boundary_distance(shell, limit=0.05), HEADWEAR_RIM_M)
    offset = np.maximum(lift * rise, 0.002)
    if hair.headwear == "beanie":
        offset += 0.004 + 0.0015 * np.sin(2 * np.pi * shell.rest[:, 2] / 0.008)
    pieces = [(displaced(shell, offset), shell.faces)]
    if hair.headwear in ("cap", "hat"):
        radius = 0.13 if hair.headwear == "cap" else rng.uniform(0.16, 0.2)
        centre = np.array([crown[0], crown[1] + (0.0 if hair.headwear == "hat" else 0.0), rim_z + 0.01])
        vertices, faces = _brim(centre, radius, front_only=hair.headwear == "cap")
        pieces.append((vertices @ head[:3, :3].T + head[:3, 3], faces))
    return _join(pieces)


def _held(kind: str, hand: np.ndarray, side: str):
    """A bag hanging from the hand, a phone or a cup in it (rest frame, at the hand joint)."""
    out = 1.0 if side == "L" else -1.0
    if kind == "bag":
        return _box(hand + np.array([out * 0.03, 0.0, -0.2]), (0.08, 0.3, 0.26))
    if kind == "phone":
        return _box(hand + np.array([out * 0.01, -0.03, -0.06]), (0.012, 0.075, 0.15))
    return _cylinder(hand + np.array([out * 0.01, -0.04, -0.07]), 0.04, 0.1)


def _box(centre, size):
    half = np.array(size) / 2
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], float) * half + centre
    faces = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4), (2, 6, 3), (3, 6, 7),
             (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]
    return corners, np.array(faces, np.int64)


def _cylinder(centre, radius, height, segments=16):
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(phi) * radius, np.sin(phi) * radius, np.zeros_like(phi)], -1)
    points = np.concatenate([ring + centre - [0, 0, height / 2], ring + centre + [0, 0, height / 2]])
    faces = [(k, (k + 1) % segments, segments + (k + 1) % segments) for k in range(segments)]
    faces += [(k, segments + (k + 1) % segments, segments + k) for k in range(segments)]
    faces += [(segments, segments + k, segments + k + 1) for k in range(1, segments - 1)]
    faces += [(0, k + 1, k) for k in range(1, segments - 1)]
    return points, np.array(faces, np.int64)


def _sphere(centre, radius, rings=10, segments=16):
    theta = np.linspace(0, np.pi, rings)
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    points = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3) * radius + centre
    return points, _grid_faces(rings, segments, closed=True)


def _ponytail(root, rng, rings=14, segments=12):
    """A tapered tube hanging from ``root`` down the back of the head (rest frame)."""
    length = rng.uniform(0.15, 0.3)
    s = np.linspace(0, 1, rings)
    path = root + np.stack([np.zeros_like(s), 0.04 * np.sin(s * 1.5), -length * s], -1)
    radius = 0.025 * (1 - 0.7 * s) + 0.004
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], -1)
    points = (path[:, None, :] + radius[:, None, None] * ring[None]).reshape(-1, 3)
    return points, _grid_faces(rings, segments, closed=True)


def _brim(centre, radius, *, front_only: bool, rings=4, segments=24):
    """A flat ring from the head's rim out to ``radius`` (a cap's peak: only its front third)."""
    inner = 0.085
    r = np.linspace(inner, radius, rings)
    span = (np.pi * 1.2, np.pi * 1.8) if front_only else (0, 2 * np.pi)
    phi = np.linspace(*span, segments, endpoint=not front_only)
    rr, pp = np.meshgrid(r, phi, indexing="ij")
    # Face towards -y: the front of the head; a slight droop towards the edge.
    points = np.stack([rr * np.cos(pp), rr * np.sin(pp) * 1.1, -0.15 * (rr - inner)], -1).reshape(-1, 3) + centre
    if front_only:
        points[:, 1] -= 0.02
    return points, _grid_faces(rings, segments, closed=not front_only)  # Cycles shades both sides


def _grid_faces(rows: int, cols: int, *, closed: bool) -> np.ndarray:
    faces = []
    for i in range(rows - 1):
        for j in range(cols if closed else cols - 1):
            a, b = i * cols + j, i * cols + (j + 1) % cols
            c, d = a + cols, b + cols
            faces += [(a, c, b), (b, c, d)]
    return np.array(faces, np.int64)
