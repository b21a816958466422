"""The numeric core: plain functions on numpy arrays. Imports neither torch nor bpy."""

from relief.core.colour import luminance
from relief.core.dome import dome_height
from relief.core.fusion import enlarge_relief, fuse_scales, upsample_height
from relief.core.gradients import divergence, edge_domain, gradient, phi1, phi2, sigmoid_variant
from relief.core.poisson import integrate_poisson, integrate_poisson_masked, solve_neumann_poisson
from relief.core.relief import depth_to_height, relief_from_height, scale_relief, stand_on_background
from relief.core.resample import detector_copy, detector_map, network_inputs, photo_to_float, resize_image, shrink_area
from relief.core.shading import shade
from relief.core.targets import height_target

__all__ = [
    "depth_to_height",
    "detector_copy",
    "detector_map",
    "divergence",
    "dome_height",
    "edge_domain",
    "enlarge_relief",
    "fuse_scales",
    "gradient",
    "height_target",
    "integrate_poisson",
    "integrate_poisson_masked",
    "luminance",
    "network_inputs",
    "phi1",
    "phi2",
    "photo_to_float",
    "relief_from_height",
    "resize_image",
    "scale_relief",
    "shade",
    "shrink_area",
    "sigmoid_variant",
    "solve_neumann_poisson",
    "stand_on_background",
    "upsample_height",
]
