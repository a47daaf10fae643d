"""Volume rendering: transmittance, weights, compositing, regularisers and mesh extraction."""

from pchands_warp.render.volume import (composite, composite_two_fields, extract_mesh, far_background_penalty,
                                        near_field_penalty, splat_composite, volume_weights)

__all__ = ["composite", "composite_two_fields", "extract_mesh", "far_background_penalty", "near_field_penalty",
           "splat_composite", "volume_weights"]
