"""Volume rendering: transmittance, weights, compositing, regularisers and mesh extraction; grid sampling; mesh
ray casting with pinhole cameras."""

from pchands_warp.render.grid import sample_grid
from pchands_warp.render.mesh import extract_mesh
from pchands_warp.render.raycast import Camera, MeshScene, render_meshes
from pchands_warp.render.rays import RayLayout
from pchands_warp.render.regularisers import (
    distortion_penalty,
    far_background_penalty,
    near_field_penalty,
    opacity_entropy,
)
from pchands_warp.render.volume import composite, composite_two_fields, splat_composite, volume_weights

__all__ = ["Camera", "MeshScene", "RayLayout", "composite", "composite_two_fields", "distortion_penalty",
           "extract_mesh", "far_background_penalty", "near_field_penalty", "opacity_entropy", "render_meshes",
           "sample_grid", "splat_composite", "volume_weights"]
