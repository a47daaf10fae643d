"""MJCF → Manipulator. MuJoCo's own compiler resolves the file (defaults, childclass, compiler angle units,
orientation forms, includes); hinge and slide joints become motions, equality constraints are ignored."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pchands_warp.core.errors import ManipulatorFileError
from pchands_warp.core.transforms import quat_from_wxyz, quat_to_matrix
from pchands_warp.io.model_files import inside_model_folder, read_xml
from pchands_warp.model.manipulator import Link, Manipulator, Motion, build_manipulator

FILE_ATTRIBUTES = {"include": "file", "mesh": "file", "hfield": "file", "texture": "file", "skin": "file",
                   "model": "file"}
FINITE_FIELDS = ("body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia", "jnt_pos",
                 "jnt_axis", "qpos0", "site_pos")


def check_references(path: Path, allow_outside: bool = False, seen=None) -> None:
    """Refuse files an MJCF model (and the files it includes) reads from outside its folder (asset folders
    included), unless ``allow_outside``; MuJoCo's compiler reads them afterwards."""
    seen = set() if seen is None else seen
    root = read_xml(path)
    compiler = root.find("compiler")
    dirs = {k: (compiler.get(k) if compiler is not None else None) for k in ("meshdir", "texturedir", "assetdir")}
    for elem in root.iter():
        attribute = FILE_ATTRIBUTES.get(elem.tag)
        name = elem.get(attribute) if attribute else None
        if not name:
            continue
        base = "" if elem.tag == "include" else (dirs["meshdir"] if elem.tag in ("mesh", "skin") else
                                                 dirs["texturedir"] if elem.tag == "texture" else None) or \
            dirs["assetdir"] or ""
        resolved = inside_model_folder(path, f"<{elem.tag} {attribute}>", name, (path.parent / base / name).resolve(),
                                       allow_outside)
        if elem.tag == "include" and resolved not in seen:
            seen.add(resolved)
            check_references(resolved, allow_outside, seen)


def load_mjcf(path, root: str | None = None, allow_outside: bool = False) -> Manipulator:
    """Load an MJCF file. Body 0 (``world``) is the root unless ``root`` names another body.

    Anchors are bodies or sites named ``A_00`` … ``A_21``. Ball and free joints raise an error; so do NaN or
    infinite numbers (MuJoCo only warns) and files read from outside the model's folder (``check_references``).
    """
    import mujoco

    path = Path(path)
    if not path.is_file():
        raise ManipulatorFileError(path, "file", "does not exist")
    check_references(path, allow_outside)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        # Kinematics needs no inertia: let massless bodies compile.
        spec.compiler.boundmass = max(spec.compiler.boundmass, 1e-9)
        spec.compiler.boundinertia = max(spec.compiler.boundinertia, 1e-12)
        model = spec.compile()
    except ValueError as err:
        raise ManipulatorFileError(path, "MJCF", str(err).strip()) from err
    for field in FINITE_FIELDS:
        values = np.asarray(getattr(model, field))
        if not np.all(np.isfinite(values)):
            raise ManipulatorFileError(path, "MJCF", f"holds NaN or infinite numbers (compiled {field})")
    limited = np.asarray(model.jnt_limited, dtype=bool)
    if not np.all(np.isfinite(np.asarray(model.jnt_range)[limited])):
        raise ManipulatorFileError(path, "MJCF", "a limited joint has a NaN or infinite range")

    def name_of(obj, i: int, prefix: str) -> str:
        return mujoco.mj_id2name(model, obj, i) or f"{prefix}{i}"

    links, joint_order = [], []
    hinge, slide = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE
    for b in range(model.nbody):
        name = name_of(mujoco.mjtObj.mjOBJ_BODY, b, "body")
        motions = []
        for j in np.flatnonzero(model.jnt_bodyid == b):
            jname = name_of(mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
            kind = mujoco.mjtJoint(int(model.jnt_type[j]))
            if kind not in (hinge, slide):
                raise ManipulatorFileError(path, f"joint '{jname}'",
                                           f"type {kind.name} is not supported (hinge and slide only)")
            lower, upper = model.jnt_range[j] if model.jnt_limited[j] else ((-np.pi,
                                                                             np.pi) if kind == hinge else (-np.inf,
                                                                                                           np.inf))
            # MuJoCo moves a joint by (qpos - qpos0); qpos0 is the joint's ref.
            ref = float(model.qpos0[model.jnt_qposadr[j]])
            motions.append(Motion(jname, "revolute" if kind == hinge else "prismatic", model.jnt_axis[j].copy(),
                                  model.jnt_pos[j].copy(), float(lower), float(upper), offset=-ref))
            joint_order.append(jname)
        rot = quat_to_matrix(quat_from_wxyz(model.body_iquat[b]))
        links.append(Link(
            name,
            None if b == 0 else name_of(mujoco.mjtObj.mjOBJ_BODY, model.body_parentid[b], "body"),
            f"{name}_fixed" if not motions else motions[0].name,
            model.body_pos[b].copy(),
            quat_from_wxyz(model.body_quat[b]),
            motions,
            float(model.body_mass[b]),
            model.body_ipos[b].copy(),
            rot @ np.diag(model.body_inertia[b]) @ rot.T,
        ))
    anchors = {}
    for s in range(model.nsite):
        sname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s)
        if sname and sname.startswith("A_"):
            anchors[sname] = (name_of(mujoco.mjtObj.mjOBJ_BODY, model.site_bodyid[s], "body"), model.site_pos[s].copy())
    for link in links:
        if link.name.startswith("A_"):
            anchors.setdefault(link.name, (link.name, np.zeros(3)))
    return build_manipulator(model.names.split(b"\0")[0].decode() or path.stem, str(path), links, joint_order,
                             root=root, anchors=anchors or None)
