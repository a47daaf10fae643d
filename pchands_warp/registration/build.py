"""Building a human template: a closed skin over the parametric hand, its tet volume and LBS weights.

The skin is the zero level set of a smooth union (polynomial smooth minimum, Quilez) of the signed distance
fields of the phalanx capsules (the collision cylinders' axes with their radii) and a rounded palm box, at the
rest configuration, meshed by Warp's marching cubes (``render.extract_mesh``), decimated by trimesh (quadric
decimation) and filled by TetGen (``physics.tetmesh.tetrahedralize``); the boundary of the tet mesh is the
template surface, so surface vertices are tet nodes. LBS weights fall off with the distance to each body (its
shapes' union: a phalanx capsule, a fingertip's capsule and sphere, or the palm box): w_b ∝ (d_b + eps)^-power
over the ``n_bones`` nearest bodies, normalised.
"""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_rotate
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.registration.template import Template

PALM_ROUNDING = 0.006  # m: the palm box's edge radius
BLEND = 0.004  # m: width of the smooth union at the knuckles and the thumb web
WEIGHT_EPS = 0.002  # m
WEIGHT_POWER = 4.0
SMOOTHING = 5  # Taubin iterations on the marching-cubes surface (removes the voxel terraces before decimation)
DECIMATION_AGGRESSION = 2  # fast-simplification's aggression: low keeps the decimated surface manifold
DECIMATION_TRIES = 10


def bones(m: Manipulator, q) -> list[tuple[int, str, np.ndarray, np.ndarray, float]]:
    """The bones at configuration ``q [dof]``: ``(body, kind, a, b, radius)`` with kind "capsule" (axis a-b,
    root frame; a sphere is one of no length) or "box" (a = centre, b = half extents, in the body frame) from the
    collision shapes."""
    rest = fk(m, np.asarray(q, dtype=np.float64)[None])
    out = []
    for shape in m.collision_shapes:
        b = m.body_index(shape.body)
        pos, quat = rest.body_pos[0, b], rest.body_quat[0, b]
        if shape.kind == "cylinder":
            radius, length = float(shape.size[0]), float(shape.size[1])
            ends = shape.pos + quat_rotate(shape.quat, np.array([[0, 0, -length / 2], [0, 0, length / 2]]))
            a, e = pos + quat_rotate(quat, ends)
            out.append((b, "capsule", a, e, radius))
        elif shape.kind == "sphere":  # a capsule of no length
            centre = pos + quat_rotate(quat, np.asarray(shape.pos, float))
            out.append((b, "capsule", centre, centre, float(shape.size[0])))
        elif shape.kind == "box":
            out.append((b, "box", np.asarray(shape.pos, float), np.asarray(shape.size, float) / 2, 0.0))
        else:
            raise InputError(f"body '{shape.body}': a human template is built from cylinders, spheres and boxes, got "
                             f"'{shape.kind}'")
    return out


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((x - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(x - (a + t[:, None] * ab), axis=1)


def _box_distance(x_local: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance to a box of half extents ``half`` centred at the origin."""
    d = np.abs(x_local) - half
    return np.linalg.norm(np.maximum(d, 0.0), axis=1) + np.minimum(d.max(1), 0.0)


def bone_distances(m: Manipulator, q, x: np.ndarray, rounding: float = PALM_ROUNDING) -> tuple[np.ndarray, list]:
    """Signed distances ``[P, n_bones]`` from root-frame points to each bone's solid, and the bones."""
    rest = fk(m, np.asarray(q, dtype=np.float64)[None])
    items = bones(m, q)
    out = np.empty((len(x), len(items)))
    for j, (b, kind, a, e, radius) in enumerate(items):
        if kind == "capsule":
            out[:, j] = _segment_distance(x, a, e) - radius
        else:
            local = quat_rotate(np.array([-1, -1, -1, 1.0]) * rest.body_quat[0, b], x - rest.body_pos[0, b]) - a
            out[:, j] = _box_distance(local, e - rounding) - rounding
    return out, items


def body_distances(m: Manipulator, q, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances ``[P, bodies]`` from root-frame points to each body's solid, the exact union (minimum) of
    its bones, and those bodies' indices: the smooth union blends between bodies only (a fingertip's sphere and its
    phalanx would otherwise bulge where they coincide) and a body takes one weight slot."""
    d, items = bone_distances(m, q, x)
    body = np.array([b for b, *_ in items])
    ids = np.array(list(dict.fromkeys(body.tolist())), dtype=np.int64)
    return np.stack([d[:, body == b].min(axis=1) for b in ids], axis=1), ids


def smooth_union(d: np.ndarray, k: float = BLEND) -> np.ndarray:
    """Polynomial smooth minimum over the last axis, folded pairwise: smin(a, b) = min - h^2 k / 4,
    h = max(k - |a - b|, 0) / k (Quilez)."""
    out = d[..., 0]
    for j in range(1, d.shape[-1]):
        b = d[..., j]
        h = np.maximum(k - np.abs(out - b), 0.0) / k
        out = np.minimum(out, b) - h * h * k / 4.0
    return out


def skin_weights(m: Manipulator, q, x: np.ndarray, n_bones: int = 4, eps: float = WEIGHT_EPS,
                 power: float = WEIGHT_POWER) -> tuple[np.ndarray, np.ndarray]:
    """``(bone_body [P, K], bone_weight [P, K])`` of root-frame points: inverse-distance weights of the
    ``n_bones`` nearest bodies (distance to the body's solid, 0 inside), normalised."""
    d, ids = body_distances(m, q, x)
    d = np.maximum(d, 0.0)
    k = min(n_bones, d.shape[1])
    nearest = np.argsort(d, axis=1)[:, :k]
    w = (np.take_along_axis(d, nearest, 1) + eps) ** -power
    w /= w.sum(1, keepdims=True)
    return ids[nearest], w


def boundary_faces(tets: np.ndarray) -> np.ndarray:
    """Faces of positively oriented tets that belong to one tet only, oriented outwards."""
    local = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
    faces = tets[:, local].reshape(-1, 3)
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.reshape(-1)] == 1]


def _decimated_volume(skin, faces: int, max_tet_volume: float) -> tuple[np.ndarray, np.ndarray]:
    """TetGen's volume of the skin decimated to about ``faces`` triangles. Quadric decimation now and then
    leaves a non-manifold edge or a self-intersection; the next budget (1 % more triangles, up to
    ``DECIMATION_TRIES``) is tried then."""
    import trimesh

    from pchands_warp.physics.tetmesh import tetrahedralize

    for k in range(DECIMATION_TRIES):
        budget = int(round(faces * (1 + 0.01 * k)))
        mesh = skin.simplify_quadric_decimation(face_count=budget, aggression=DECIMATION_AGGRESSION) \
            if faces and len(skin.faces) > budget else skin
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
        if not mesh.is_watertight:
            continue
        try:
            return tetrahedralize(mesh.vertices, mesh.faces, max_volume=max_tet_volume, keep_surface=True)
        except RuntimeError:  # TetGen: the decimated surface intersects itself
            continue
    raise InputError(f"no decimation of the skin to {faces}-{budget} triangles gave a closed, "
                     "self-intersection-free surface; try another budget or voxel", parameter="faces")


def human_template(m: Manipulator, voxel: float = 0.0015, faces: int = 6000, max_tet_volume: float = 2e-8,
                   n_bones: int = 4, name: str | None = None) -> Template:
    """A template over a human hand manipulator at its rest configuration (q = 0 clipped to the limits).

    ``voxel`` is the marching-cubes grid spacing (m), ``faces`` the surface's triangle budget after decimation,
    ``max_tet_volume`` TetGen's tet volume bound (m^3). Needs the ``mesh`` extra (TetGen, fast-simplification).
    """
    import trimesh

    from pchands_warp.render.mesh import extract_mesh

    q0 = m.clipped_zero
    items = bones(m, q0)
    ends = np.concatenate([np.stack([a, e]) for _, kind, a, e, _ in items if kind == "capsule"])
    box_corners = []
    rest = fk(m, q0[None])
    for b, kind, c, half, _ in items:
        if kind == "box":
            corners = c + half * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
            box_corners.append(rest.body_pos[0, b] + quat_rotate(rest.body_quat[0, b], corners))
    extent = np.concatenate([ends, *box_corners])
    lower, upper = extent.min(0) - 0.02, extent.max(0) + 0.02
    shape = np.ceil((upper - lower) / voxel).astype(int) + 1
    axes = [np.linspace(lower[i], lower[i] + voxel * (shape[i] - 1), shape[i]) for i in range(3)]
    upper = np.array([ax[-1] for ax in axes])
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    sdf = smooth_union(body_distances(m, q0, grid)[0]).reshape(shape)
    skin = trimesh.smoothing.filter_taubin(extract_mesh(-sdf, 0.0, lower, upper), iterations=SMOOTHING)
    nodes, tets = _decimated_volume(skin, faces, max_tet_volume)
    surface = boundary_faces(tets)
    on_surface = np.unique(surface)
    order = np.concatenate([on_surface, np.setdiff1d(np.unique(tets), on_surface)])
    remap = np.full(len(nodes), -1)
    remap[order] = np.arange(len(order))
    nodes, tets, surface = nodes[order], remap[tets], remap[surface]
    body, weight = skin_weights(m, q0, nodes, n_bones)
    return Template(name=name or m.name, manipulator=m, rest_q=q0, nodes=nodes, faces=surface,
                    n_surface=len(on_surface), bone_body=body, bone_weight=weight, tets=tets, source=m.source)
