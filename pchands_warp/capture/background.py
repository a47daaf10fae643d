"""The backdrop behind the capture volume: a learned latitude-longitude texture on a sphere around the rig (or
at infinity), what a ray shows through the transmittance left after the field (C = sum_i w_i c_i + T_N c_bg).

A 2-D texture lookup, so torch's ``grid_sample`` does it (bilinear, differentiable w.r.t. the texture).
"""

from __future__ import annotations

import numpy as np

TEXEL_PIXELS = 2.0  # backdrop texel / the footprint of a training pixel on it (finer overfits each view: README)


def sphere_exit(origins, directions, center, radius: float) -> np.ndarray:
    """Distances ``[N]`` along unit ``directions [N, 3]`` from ``origins [N, 3]`` inside the sphere of ``radius``
    around ``center`` to where each ray leaves it (numpy; ``Backdrop.coordinates`` is the torch twin)."""
    o = np.asarray(origins, dtype=np.float64) - np.asarray(center, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    b = np.einsum("ij,ij->i", o, d)
    return -b + np.sqrt(b * b - (np.einsum("ij,ij->i", o, o) - radius ** 2))


def backdrop_size(cameras, center, radius: float | None, texel_pixels: float = TEXEL_PIXELS) -> tuple[int, int]:
    """``(longitude, latitude)`` texels whose size is ``texel_pixels`` times the median footprint of a pixel on
    the backdrop, as seen from its centre: a pixel's angle 1 / f times (the camera's distance to the backdrop
    along its axis / the radius); at infinity (``radius`` None), the pixel angle itself."""
    footprints = []
    for camera in cameras:
        pixel = 1.0 / float(np.asarray(camera.K)[0, 0])
        if radius is not None:
            axis = np.asarray(camera.world_to_camera, dtype=np.float64)[2:3, :3]  # the camera's z axis in the world
            pixel *= float(sphere_exit(np.asarray(camera.center)[None], axis, center, radius)[0]) / radius
        footprints.append(pixel)
    longitude = int(np.ceil(2.0 * np.pi / (texel_pixels * float(np.median(footprints)))))
    longitude += longitude % 2
    return longitude, longitude // 2


class Backdrop:
    """``texture [1, 3, H, W]`` raw colours (sigmoid applied) over longitude (width) and latitude (height) of
    the sphere of ``radius`` around ``center``, or of the ray direction when ``radius`` is None."""

    def __init__(self, center, radius: float | None, size: tuple[int, int], device: str):
        import torch

        width, height = size
        self.center = None if center is None else np.asarray(center, dtype=np.float64)
        self.radius = radius
        self.texture = torch.zeros((1, 3, height, width), dtype=torch.float32, device=device, requires_grad=True)

    def coordinates(self, origins, directions):
        """``grid_sample`` coordinates ``[R, 2]`` in [-1, 1] of where rays meet the backdrop."""
        import torch

        if self.radius is None:
            p = directions
        else:
            o = origins - torch.as_tensor(self.center, dtype=torch.float32, device=origins.device)
            b = (o * directions).sum(dim=1)
            s = -b + torch.sqrt((b * b - ((o * o).sum(dim=1) - self.radius ** 2)).clamp(min=0.0))
            p = (o + s[:, None] * directions) / self.radius
        longitude = torch.atan2(p[:, 1], p[:, 0]) / np.pi
        latitude = -torch.asin(p[:, 2].clamp(-1.0, 1.0)) / (0.5 * np.pi)  # image rows run from the top down
        return torch.stack([longitude, latitude], dim=1)

    def color(self, coordinates):
        """RGB ``[R, 3]`` at ``coordinates [R, 2]`` (differentiable w.r.t. the texture)."""
        import torch

        values = torch.nn.functional.grid_sample(self.texture, coordinates[None, None], mode="bilinear",
                                                 padding_mode="border", align_corners=False)
        return torch.sigmoid(values[0, :, 0].T)
