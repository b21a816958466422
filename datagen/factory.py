"""One scene from its number to its shard samples: sample, pose, frame, render.

:class:`SceneFactory` is what ``datagen build`` and ``benchmarks/datagen_cost.py`` both run, so the
benchmark measures the build's own code. It loads the body model and Blender once.
"""

from __future__ import annotations

import platform
from typing import Iterator

import numpy as np

from datagen.bodies import BodyModel, PersonMesh, check_clearance
from datagen.cameras import frame_views
from datagen.config import BuildConfig
from datagen.recipe import Recipe, recipe_sha256
from datagen.sampling import sample_scene
from datagen.scene import Light, Scene
from relief import __version__
from relief.shards import Sample


class SceneFactory:
    """Renders scenes of one build configuration (its recipe, lights and render settings).

    Args:
        config: the build; ``config.render`` sets the resolution and Cycles settings.
        recipe: the loaded recipe of ``config.recipe``.
        lights: the resolved lights to draw from (one split of the manifest).
        bodies: a loaded body model to share (loaded here if None).
    """

    def __init__(self, config: BuildConfig, recipe: Recipe, lights: list[Light], *, bodies: BodyModel | None = None):
        from datagen.blender import Renderer

        self.config, self.recipe, self.lights = config, recipe, lights
        self.bodies = bodies or BodyModel()
        self.renderer = Renderer(config.render)
        self.versions = {**self.bodies.versions, **self.renderer.versions, "numpy": np.__version__,
                         "photo2relief": __version__, "python": platform.python_version()}

    def describe(self, scene: int, attempt: int = 0, *, views: int | None = None,
                 photos_per_view: int | None = None) -> tuple[Scene, list[PersonMesh]]:
        """The framed description of one scene attempt and its persons' meshes.

        Raises:
            datagen.bodies.PoseError, datagen.bodies.PlacementError: the attempt cannot be built.
        """
        config = self.config
        sampled = sample_scene(config.seed, scene, self.recipe, self.lights,
                               views=views or config.views, photos_per_view=photos_per_view or config.photos_per_view,
                               attempt=attempt)
        people = [self.bodies.person(spec) for spec in sampled.persons]
        check_clearance(people)
        return frame_views(sampled, people, config.render.resolution), people

    def samples(self, scene: int, attempt: int = 0, *, views: int | None = None,
                photos_per_view: int | None = None) -> Iterator[Sample]:
        """The shard samples of one scene attempt, one per view, rendered as they are asked for."""
        description, people = self.describe(scene, attempt, views=views, photos_per_view=photos_per_view)
        persons = persons_record(description, people)
        for index, (view, pixels) in enumerate(zip(description.views, self.renderer.render(description, people))):
            yield Sample(key=f"s{scene:06d}_v{index:02d}", photos=pixels["photos"], mask=pixels["mask"],
                         meta=self.sample_meta(description, index, persons), depth=pixels["depth"],
                         albedo=pixels["albedo"], normals=pixels["normals"])

    def sample_meta(self, description: Scene, index: int, persons: list[dict]) -> dict:
        """A view's metadata (shard format v2): camera, lights with their split, persons, recipe."""
        record = description.to_json()
        view = record["views"][index]
        illuminations = [{"id": p["light"]["id"], "kind": p["light"]["kind"], "params": p["light"]["params"],
                          "split": p["light"]["split"], "sha256": p["light"]["sha256"],
                          "rotation_deg": p["rotation_deg"], "strength": p["strength"],
                          "exposure_key": p["exposure_key"]} for p in view["photos"]]
        return {
            "K": view["camera"]["K"], "cam_to_world": view["camera"]["cam_to_world"], "illuminations": illuminations,
            "seed": description.seed, "scene": description.scene, "view": index, "attempt": description.attempt,
            "render_seed": description.render_seed, "camera": {**view["shot"], **view["camera"]},
            "persons": persons, "ground": record["ground"], "backdrop": record["backdrop"],
            "recipe": description.recipe, "recipe_sha256": recipe_sha256(self.recipe),
            "config": self.config.as_dict(), "versions": self.versions,
        }


def persons_record(description: Scene, people: list[PersonMesh]) -> list[dict]:
    """Per mask id: the person's description with the pose actually used instead of the candidates."""
    out = []
    for mask_id, (spec, mesh) in enumerate(zip(description.to_json()["persons"], people), start=1):
        record = {k: v for k, v in spec.items() if k != "pose_candidates"}
        out.append({"mask_id": mask_id, **record, "pose": spec["pose_candidates"][mesh.pose_index],
                    "pose_candidate": mesh.pose_index})
    return out
