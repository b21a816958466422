"""The configuration of a ``datagen build``: one frozen dataclass, saved with every shard."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

# Downloaded or built once and reused: anny's model cache and the fetched light files.
CACHE_ROOT = Path(os.environ.get("PHOTO2RELIEF_CACHE", Path(__file__).resolve().parents[1] / ".cache"))


@dataclass(frozen=True)
class RenderSettings:
    """Every Cycles setting the factory touches (Blender's defaults are never relied on).

    Attributes:
        resolution: square image side, pixels.
        samples: path-tracing samples per pixel (the adaptive sampler may stop earlier).
        adaptive_threshold: noise level at which a pixel stops sampling.
        adaptive_min_samples: samples before adaptive stopping may start.
        denoise: OpenImageDenoise on the photos, with albedo and normal guides.
        denoise_prefilter: ``FAST`` or ``ACCURATE`` guide prefiltering.
        max_bounces, diffuse_bounces, glossy_bounces, transmission_bounces,
        transparent_bounces: light path limits.
        clamp_indirect: clamps fireflies from indirect light (0 = off).
        filter_width: pixel filter width, pixels.
        world_map_resolution: side of the world light's importance map. Blender's automatic
            choice rebuilds a map of the HDRI's size for every photo (0.85 CPU-core-s each at
            1024x512); 256 costs nothing measurable and samples the sky as well.
    """

    resolution: int = 256
    samples: int = 12
    adaptive_threshold: float = 0.05
    adaptive_min_samples: int = 8
    denoise: bool = True
    denoise_prefilter: str = "FAST"
    max_bounces: int = 4
    diffuse_bounces: int = 2
    glossy_bounces: int = 1
    transmission_bounces: int = 0
    transparent_bounces: int = 2
    clamp_indirect: float = 5.0
    filter_width: float = 1.5
    world_map_resolution: int = 256


@dataclass(frozen=True)
class BuildConfig:
    """One dataset build.

    Attributes:
        scenes: scene indices ``0 .. scenes-1`` make the dataset.
        seed: the dataset seed; scene k's content depends on (seed, k) only.
        recipe: a name in ``blender_scenes/`` or a TOML path.
        views: viewpoints per scene (None: the recipe's).
        photos_per_view: illuminations, hence photos, per view (None: the recipe's).
        split: which manifest split the lights come from (``train`` or ``validation``).
        shard_index, shard_count: this worker builds the scenes k with
            ``k % shard_count == shard_index``.
        max_attempts: tries per scene before it is skipped with a logged reason.
        render: the Cycles settings.
    """

    scenes: int
    seed: int = 0
    recipe: str = "default"
    views: int | None = None
    photos_per_view: int | None = None
    split: str = "train"
    shard_index: int = 0
    shard_count: int = 1
    max_attempts: int = 3
    render: RenderSettings = field(default_factory=RenderSettings)

    def as_dict(self) -> dict:
        return asdict(self)

    def my_scenes(self) -> list[int]:
        """The scene indices this worker builds, in order."""
        if not 0 <= self.shard_index < self.shard_count:
            raise ValueError(f"shard index {self.shard_index} is outside 0..{self.shard_count - 1}")
        return [k for k in range(self.scenes) if k % self.shard_count == self.shard_index]
