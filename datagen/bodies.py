"""Posed, dressed anny bodies as triangle meshes (numpy out; torch and warp inside).

Uses anny's ``anny-full`` topology (CC0 MakeHuman-derived data; never the SMPL ones), whose
vertices match ``anny/data/mpfb2/3dobjs/base.obj``: that file's face groups give the skin,
the eyes and the proxy shells ``helper-tights`` (cut into top, bottom and shoes by each
vertex's strongest skinning bone), ``helper-skirt`` and ``helper-hair``, which follow the
pose. Self-intersecting poses are rejected with anny's triangle-triangle test.

The one-time anny cache (about 2 minutes, 0.9 GB) is built into ``.cache/anny`` at the
repository root, or ``$PHOTO2RELIEF_CACHE/anny``, and reused.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.spatial

from datagen.config import CACHE_ROOT
from datagen.scene import Person

# Body parts by the strongest skinning bone of a vertex, for cutting the tights shell.
_TOP_BONES = ("spine04", "spine03", "spine02", "spine01", "clavicle", "shoulder01")
_SLEEVE_SHORT = ("upperarm01", "upperarm02")
_SLEEVE_LONG = ("lowerarm01", "lowerarm02")
_BOTTOM_BONES = ("root", "spine05", "pelvis", "upperleg01", "upperleg02")
_LEG_LONG = ("lowerleg01", "lowerleg02")
_SHOE_BONES = ("foot", "toe")
# Clothing and hair are pushed out along their normals so the skin does not show through;
# the skirt, which hangs over the top's hem, further out than the top.
CLOTH_OFFSET_M = 0.004
SKIRT_OFFSET_M = 0.012
# A pose is rejected when more triangles than this collide (the rest pose has a few).
MAX_COLLIDING_TRIANGLES = 40


class PoseError(RuntimeError):
    """No candidate pose of a person was free of self-intersection."""


class PlacementError(RuntimeError):
    """Two persons' bodies touch or interpenetrate."""


@dataclass
class PersonMesh:
    """One posed person in world coordinates (metres, Z up, standing on z = 0).

    Attributes:
        vertices: ``(V, 3)`` float32.
        parts: part name -> ``(F, 3)`` int32 triangles into ``vertices``; parts are
            ``skin``, ``eyes``, ``top``, ``bottom``, ``shoes`` and optionally ``skirt``, ``hair``.
        pose_index: which of the person's candidate poses was used.
    """

    vertices: np.ndarray
    parts: dict[str, np.ndarray]
    pose_index: int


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
        self.model = anny.Anny(topology="anny-full")
        self.bone_labels = list(self.model.bone_labels)
        from anny.utils.collision import SelfInterpenetrationModule

        self._collision = SelfInterpenetrationModule(self.model)
        self.versions = {"anny": getattr(anny, "__version__", _package_version("anny")), "torch": torch.__version__}
        weights = self.model.vertex_bone_weights.numpy()
        indices = self.model.vertex_bone_indices.numpy()
        strongest = indices[np.arange(len(indices)), weights.argmax(axis=1)]
        self._bone_of_vertex = np.array([self.bone_labels[i] for i in strongest])
        self._groups = _obj_face_groups(Path(anny.__file__).parent / "data" / "mpfb2" / "3dobjs" / "base.obj",
                                        self.model.base_mesh_vertex_indices.numpy())

    def person(self, spec: Person) -> PersonMesh:
        """The posed, dressed, placed mesh of one person of a scene description."""
        torch = self._torch
        phenotype = {k: torch.tensor([float(v)], dtype=torch.float64) for k, v in spec.phenotype.items()}
        for index, pose in enumerate(spec.pose_candidates):
            with torch.no_grad():
                out = self.model(pose_parameters=self._pose_matrices(pose), phenotype_kwargs=phenotype)
                vertices = out["vertices"][0]
                colliding = int((self._collision.detect_self_intersections(vertices) >= 0).sum())
            if colliding <= MAX_COLLIDING_TRIANGLES:
                break
        else:
            raise PoseError(f"all {len(spec.pose_candidates)} candidate poses intersect themselves")
        vertices = vertices.numpy()
        parts = self._dress(spec)
        vertices = _offset_cloth(vertices, parts)
        vertices = _place(vertices, spec.yaw_deg, spec.position_m)
        return PersonMesh(vertices.astype(np.float32), parts, index)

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

    def _dress(self, spec: Person) -> dict[str, np.ndarray]:
        groups = self._groups
        tights = groups["helper-tights"]
        bone = self._bone_of_vertex
        face_bone = np.array([_family(b) for b in bone[tights[:, 0]]])
        top = set(_TOP_BONES)
        if spec.sleeves in ("short", "long"):
            top |= set(_SLEEVE_SHORT)
        if spec.sleeves == "long":
            top |= set(_SLEEVE_LONG)
        bottom = set(_BOTTOM_BONES) | (set(_LEG_LONG) if spec.legs == "long" else set())
        parts = {
            "skin": groups["body"],
            "eyes": np.concatenate([groups["helper-l-eye"], groups["helper-r-eye"]]),
            "top": tights[np.isin(face_bone, list(top))],
            "bottom": tights[np.isin(face_bone, list(bottom))],
            "shoes": tights[np.isin(face_bone, list(_SHOE_BONES))],
        }
        if spec.skirt:
            parts["skirt"] = groups["helper-skirt"]
            del parts["bottom"]  # bare legs under a skirt; trousers would show through it
        if spec.hair:
            parts["hair"] = groups["helper-hair"]
        return {name: faces.astype(np.int32) for name, faces in parts.items()}


def check_clearance(people: list[PersonMesh], *, min_gap_m: float = 0.01) -> None:
    """Raise :class:`PlacementError` if two persons come closer than ``min_gap_m``."""
    for i in range(len(people)):
        tree = scipy.spatial.cKDTree(people[i].vertices)
        for j in range(i + 1, len(people)):
            distance, _ = tree.query(people[j].vertices, distance_upper_bound=min_gap_m)
            if np.isfinite(distance).any():
                raise PlacementError(f"persons {i + 1} and {j + 1} touch or interpenetrate")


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


def _place(vertices: np.ndarray, yaw_deg: float, position: list[float]) -> np.ndarray:
    """Turn about z, stand on z = 0, and move the body's centre to ``position`` (x, y)."""
    rotated = vertices @ _euler_xyz(0.0, 0.0, yaw_deg).T
    centre = (rotated.min(axis=0) + rotated.max(axis=0)) / 2
    return rotated - np.array([centre[0] - position[0], centre[1] - position[1], rotated[:, 2].min()])


def _offset_cloth(vertices: np.ndarray, parts: dict[str, np.ndarray]) -> np.ndarray:
    out = vertices.copy()
    for name in ("top", "bottom", "shoes", "skirt", "hair"):
        faces = parts.get(name)
        if faces is None or not len(faces):
            continue
        used = np.unique(faces)
        offset = SKIRT_OFFSET_M if name == "skirt" else CLOTH_OFFSET_M
        out[used] += offset * _vertex_normals(vertices, faces)[used]
    return out


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    face_normals = np.cross(b - a, c - a)  # area-weighted
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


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
