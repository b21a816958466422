"""Cost of Blender's cloth simulator for one garment, against the displacement model in use.

A loose top (the person's top shell pushed 1.5 cm out in the rest pose) is simulated over
``--frames`` frames while the body morphs from the rest pose into the sampled pose (a shape
key on the skin, the collision object), with Blender's default cloth quality. Prints the
simulation's CPU-core-seconds, the displacement model's for the same person, their ratio,
and how far the simulated cloth ends from the displaced one (median distance, mm).

    python benchmarks/cloth.py [--frames 20] [--scene 0]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np


def cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--scene", type=int, default=0)
    args = parser.parse_args()
    import bpy
    import torch

    from datagen.bodies import BodyModel
    from datagen.garments import cut_shell, displaced, subdivide
    from datagen.lights import resolve_lights
    from datagen.recipe import load_recipe
    from datagen.sampling import sample_scene
    from relief.manifest import load_manifest

    bodies = BodyModel()
    spec = sample_scene(0, args.scene, load_recipe("default"), resolve_lights(load_manifest(), {})).persons[0]
    cpu = cpu_seconds()
    mesh = bodies.person(spec)
    displacement_cpu = cpu_seconds() - cpu
    phenotype = {k: torch.tensor([float(v)], dtype=torch.float64) for k, v in spec.phenotype.items()}
    pose = spec.pose_candidates[mesh.pose_index]
    with torch.no_grad():
        out = bodies.model(pose_parameters=bodies._pose_matrices(pose), phenotype_kwargs=phenotype)
    rest, posed = out["rest_vertices"][0].numpy(), out["vertices"][0].numpy()
    groups = bodies.topology.groups
    skin = cut_shell(rest, posed, groups["body"])
    tights = groups["helper-tights"]
    torso = np.isin(bodies.topology.bone_family[tights[:, 0]], ["spine04", "spine03", "spine02", "spine01", "clavicle",
                                                                 "shoulder01", "upperarm01", "upperarm02"])
    top = subdivide(cut_shell(rest, rest, tights[torso]))
    start = displaced(top, np.full(len(top.rest), 0.015))

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene

    def obj(name, vertices, faces):
        data = bpy.data.meshes.new(name)
        data.from_pydata(vertices.tolist(), [], faces.tolist())
        o = bpy.data.objects.new(name, data)
        scene.collection.objects.link(o)
        return o

    body = obj("body", skin.rest, skin.faces)
    body.shape_key_add(name="rest")
    key = body.shape_key_add(name="posed")
    key.data.foreach_set("co", skin.posed.astype(np.float32).ravel())
    key.value = 0.0
    key.keyframe_insert("value", frame=1)
    key.value = 1.0
    key.keyframe_insert("value", frame=max(2, args.frames - 5))
    body.modifiers.new("collision", "COLLISION")
    cloth = obj("cloth", start, top.faces)
    cloth.modifiers.new("cloth", "CLOTH")
    scene.frame_start, scene.frame_end = 1, args.frames
    cpu, wall = cpu_seconds(), time.perf_counter()
    for frame in range(1, args.frames + 1):
        scene.frame_set(frame)
    simulation_cpu, simulation_wall = cpu_seconds() - cpu, time.perf_counter() - wall
    evaluated = cloth.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    simulated = np.array([v.co[:] for v in evaluated.vertices])
    posed_top = subdivide(cut_shell(rest, posed, tights[torso]))
    reference = displaced(posed_top, np.full(len(posed_top.rest), 0.015))
    distance = np.linalg.norm(simulated - reference, axis=1)
    print(
        f"cloth simulation of a {len(top.faces)}-triangle top over {args.frames} frames: "
        f"{simulation_cpu:.1f} CPU-core-s "
        f"({simulation_wall:.1f} s wall); the displacement model dresses the whole person in {displacement_cpu:.2f} "
        f"CPU-core-s (posing included); ratio {simulation_cpu / max(displacement_cpu, 1e-9):.0f}x"
    )
    print(f"simulated cloth vs the pose-following shell: median {1000 * np.median(distance):.0f} mm, "
          f"90th percentile {1000 * np.percentile(distance, 90):.0f} mm apart")


if __name__ == "__main__":
    main()
