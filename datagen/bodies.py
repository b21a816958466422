"""Posed, dressed anny bodies as triangle meshes (numpy out; torch and warp inside).

Uses anny's ``anny-full`` topology (CC0 MakeHuman-derived data; never the SMPL ones), whose
vertices match ``anny/data/mpfb2/3dobjs/base.obj``: that file's face groups give the skin,
the eyes, the joint positions and the proxy shells ``helper-tights``, ``helper-skirt`` and
``helper-hair``, which follow the pose; :mod:`datagen.dressing` makes the garments and hair
from them. Self-intersecting poses are rejected with anny's triangle-triangle test.

The one-time anny cache (about 2 minutes, 0.9 GB) is built into ``.cache/anny`` at the
repository root, or ``$PHOTO2RELIEF_CACHE/anny``, and reused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.spatial

from datagen.config import CACHE_ROOT
from datagen.dressing import Topology, dress
from datagen.scene import Person

# A pose is rejected when more triangles than this collide (the rest pose has a few).
MAX_COLLIDING_TRIANGLES = 40


class PoseError(RuntimeError):
    """No candidate pose of a person was free of self-intersection."""


class PlacementError(RuntimeError):
    """Two persons' bodies touch or interpenetrate."""


@dataclass
class PersonMesh:
    """One posed, dressed person in world coordinates (metres, Z up, standing on z = 0).

    Attributes:
        parts: material name -> ``((N, 3) float32 vertices, (F, 3) int32 triangles)``.
        pose_index: which of the person's candidate poses was used.
        head_top_m: the height of the top of the head (hair excluded), for framing.
        chest: ``(4, 4)`` world frame on the front of the chest, below the shoulders by the
            top's print offset: columns the person's left (a viewer's right), up, out of the
            chest, and the origin; where a print is projected (None without a print).
    """

    parts: dict[str, tuple[np.ndarray, np.ndarray]]
    pose_index: int
    head_top_m: float
    chest: np.ndarray | None = None

    @property
    def vertices(self) -> np.ndarray:
        """Every part's vertices, ``(N, 3)``."""
        return np.concatenate([vertices for vertices, _ in self.parts.values()])


class BodyModel:
    """anny with its proxy shells; build once, then :meth:`person` per scene person."""

    def __init__(self, cache_dir: str | Path | None = None):
        import warp

        warp.config.quiet = True
        import anny
        import anny.paths
        import torch

        self._torch = torch
        cache = Path(cache_dir) if cache_dir else CACHE_ROOT / "anny"
        cache.mkdir(parents=True, exist_ok=True)
        anny.paths.set_anny_cache_path(cache)
        # With the facial actions (recipe v3's expressions); all zero, the face is exactly
        # the model's without them.
        self.model = anny.Anny(topology="anny-full", facial_actions="all")
        self.bone_labels = list(self.model.bone_labels)
        from anny.utils.collision import SelfInterpenetrationModule

        self._collision = SelfInterpenetrationModule(self.model)
        self.versions = {"anny": getattr(anny, "__version__", _package_version("anny")), "torch": torch.__version__}
        weights = self.model.vertex_bone_weights.numpy()
        indices = self.model.vertex_bone_indices.numpy()
        strongest = indices[np.arange(len(indices)), weights.argmax(axis=1)]
        groups = _obj_face_groups(Path(anny.__file__).parent / "data" / "mpfb2" / "3dobjs" / "base.obj",
                                  self.model.base_mesh_vertex_indices.numpy())
        self.topology = Topology(groups, np.array([_family(self.bone_labels[i]) for i in strongest]))

    def person(self, spec: Person) -> PersonMesh:
        """The posed, dressed, placed mesh of one person of a scene description."""
        torch = self._torch
        phenotype = {k: torch.tensor([float(v)], dtype=torch.float64) for k, v in spec.phenotype.items()}
        expression = {k: torch.tensor([float(v)], dtype=torch.float64) for k, v in spec.expression.items()} or None
        for index, pose in enumerate(spec.pose_candidates):
            with torch.no_grad():
                out = self.model(pose_parameters=self._pose_matrices(pose), phenotype_kwargs=phenotype,
                                 facial_actions=expression)
                vertices = out["vertices"][0]
                colliding = int((self._collision.detect_self_intersections(vertices) >= 0).sum())
            if colliding <= MAX_COLLIDING_TRIANGLES:
                break
        else:
            raise PoseError(f"all {len(spec.pose_candidates)} candidate poses intersect themselves")
        rest, posed = out["rest_vertices"][0].numpy(), vertices.numpy()
        head = self.bone_labels.index("head")
        head_transform = out["bone_poses"][0, head].numpy() @ np.linalg.inv(out["rest_bone_poses"][0, head].numpy())
        hands = {side: out["bone_poses"][0, self.bone_labels.index(f"wrist.{side}")].numpy()
                 @ np.linalg.inv(out["rest_bone_poses"][0, self.bone_labels.index(f"wrist.{side}")].numpy())
                 for side in "LR"}
        parts = dress(spec, pose, rest, posed, self.topology, head_transform, hands)
        skull = posed[np.unique(self.topology.groups["body"])]
        skull = skull[self.topology.bone_family[np.unique(self.topology.groups["body"])] == "head"]
        rotation, shift = _placement(parts["skin"][0], np.concatenate([v for v, _ in parts.values()]), spec.yaw_deg,
                                     spec.position_m)
        placed = {name: ((v @ rotation.T + shift).astype(np.float32), f) for name, (v, f) in parts.items()}
        head_top = float((skull @ rotation.T + shift)[:, 2].max())
        chest = None
        printed = spec.materials["top"].print
        if printed is not None:
            spine = self.bone_labels.index("spine03")
            torso = out["bone_poses"][0, spine].numpy() @ np.linalg.inv(out["rest_bone_poses"][0, spine].numpy())
            chest = _chest_frame(rest, self.topology, torso, printed.below_shoulders_m)
            placement = np.eye(4)
            placement[:3, :3], placement[:3, 3] = rotation, shift
            chest = placement @ chest
        return PersonMesh(placed, index, head_top, chest)

    def _pose_matrices(self, pose: dict[str, list[float]]) -> dict:
        torch = self._torch
        matrices = {}
        for bone, (rx, ry, rz) in pose.items():
            if bone not in self.bone_labels:
                raise ValueError(f"unknown bone {bone!r} in pose")
            m = np.eye(4)
            m[:3, :3] = _euler_xyz(rx, ry, rz)
            matrices[bone] = torch.tensor(m[None], dtype=torch.float64)
        return matrices


def check_clearance(people: list[PersonMesh], *, min_gap_m: float = 0.01) -> None:
    """Raise :class:`PlacementError` if two persons come closer than ``min_gap_m``."""
    for i in range(len(people)):
        tree = scipy.spatial.cKDTree(people[i].vertices)
        for j in range(i + 1, len(people)):
            distance, _ = tree.query(people[j].vertices, distance_upper_bound=min_gap_m)
            if np.isfinite(distance).any():
                raise PlacementError(f"persons {i + 1} and {j + 1} touch or interpenetrate")


def _chest_frame(rest: np.ndarray, topology, torso: np.ndarray, below_m: float) -> np.ndarray:
    """The posed frame of a print on the chest: rest-pose axes (left +X, up +Z, out -Y, as
    anny's body faces -Y) at the front of the torso ``below_m`` under the shoulders, carried
    by the spine bone's rest-to-posed ``torso`` transform."""
    shoulders = (topology.joint(rest, "l-shoulder") + topology.joint(rest, "r-shoulder")) / 2
    z = shoulders[2] - below_m
    body = rest[np.unique(topology.groups["body"])]
    front = body[(np.abs(body[:, 0]) < 0.06) & (np.abs(body[:, 2] - z) < 0.03)]
    y = float(front[:, 1].min()) if len(front) else float(shoulders[1]) - 0.12
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2] = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)
    frame[:3, 3] = (0.0, y, z)
    return torso @ frame


def _family(bone: str) -> str:
    """``upperarm01.L`` -> ``upperarm01``; ``toe3-2.R`` -> ``toe``; ``spine03`` stays."""
    base = bone.split(".")[0]
    return "toe" if base.startswith("toe") else base


def _euler_xyz(rx: float, ry: float, rz: float) -> np.ndarray:
    """``Rz @ Ry @ Rx`` from degrees."""
    x, y, z = np.radians([rx, ry, rz])
    rot_x = np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    rot_y = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rot_z = np.array([[np.cos(z), -np.sin(z), 0], [np.sin(z), np.cos(z), 0], [0, 0, 1]])
    return rot_z @ rot_y @ rot_x


def _placement(body: np.ndarray, everything: np.ndarray, yaw_deg: float, position) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and shift that turn a person about z, move the body's centre to ``position``
    (x, y; the clothes do not move it) and stand the lowest point of everything on z = 0."""
    rotation = _euler_xyz(0.0, 0.0, yaw_deg)
    rotated = body @ rotation.T
    centre = (rotated.min(axis=0) + rotated.max(axis=0)) / 2
    lowest = (everything @ rotation.T)[:, 2].min()
    return rotation, -np.array([centre[0] - position[0], centre[1] - position[1], lowest])


def _obj_face_groups(path: Path, base_vertex_of_model: np.ndarray) -> dict[str, np.ndarray]:
    """Triangulated faces per ``g`` group of an OBJ, in model vertex indices."""
    model_of_base = np.full(int(base_vertex_of_model.max()) + 1, -1, dtype=np.int64)
    model_of_base[base_vertex_of_model] = np.arange(len(base_vertex_of_model))
    groups: dict[str, list] = {}
    current = None
    with open(path) as handle:
        for line in handle:
            if line.startswith("g "):
                current = line.split()[1]
            elif line.startswith("f ") and current is not None:
                corners = [int(token.split("/")[0]) - 1 for token in line.split()[1:]]
                for k in range(1, len(corners) - 1):  # fan-triangulate quads
                    groups.setdefault(current, []).append((corners[0], corners[k], corners[k + 1]))
    out = {}
    for name, faces in groups.items():
        mapped = model_of_base[np.array(faces)]
        out[name] = mapped[(mapped >= 0).all(axis=1)]
    return out


def _package_version(name: str) -> str:
    from importlib.metadata import version

    return version(name)
