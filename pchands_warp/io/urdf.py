"""URDF → Manipulator, parsed with ElementTree (mimic joints followed as the file says)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import ManipulatorFileError
from pchands_warp.core.transforms import quat_from_axis_angle, quat_from_rpy, quat_to_matrix, transform_multiply
from pchands_warp.io.model_files import inside_model_folder, read_xml
from pchands_warp.kernels.fk import JOINT_FIXED, JOINT_PRISMATIC
from pchands_warp.model.manipulator import CollisionShape, Link, Manipulator, Motion, build_manipulator

SUPPORTED_JOINTS = ("revolute", "continuous", "prismatic", "fixed")
INERTIA_TOLERANCE = 1e-12  # kg m^2: how negative an inertia eigenvalue may be from rounding


def _floats(path, element: str, text: str | None, count: int, default=None) -> np.ndarray:
    """``count`` finite numbers from an attribute (NaN, inf and overflowing values are refused)."""
    if text is None:
        if default is None:
            raise ManipulatorFileError(path, element, "is missing")
        return np.asarray(default, dtype=np.float64)
    try:
        values = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError:
        raise ManipulatorFileError(path, element, f"expected {count} numbers, got '{text}'") from None
    if values.size != count:
        raise ManipulatorFileError(path, element, f"expected {count} numbers, got '{text}'")
    if not np.all(np.isfinite(values)):
        raise ManipulatorFileError(path, element, f"expected finite numbers, got '{text}'")
    return values


def _positive(path, element: str, values: np.ndarray) -> np.ndarray:
    if not np.all(values > 0):
        raise ManipulatorFileError(path, element, f"expected positive sizes, got {values.tolist()}")
    return values


def _origin(path, where: str, elem) -> tuple[np.ndarray, np.ndarray]:
    origin = elem.find("origin") if elem is not None else None
    if origin is None:
        return np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
    xyz = _floats(path, f"{where} origin xyz", origin.get("xyz"), 3, np.zeros(3))
    rpy = _floats(path, f"{where} origin rpy", origin.get("rpy"), 3, np.zeros(3))
    return xyz, quat_from_rpy(rpy)


def mesh_reference(path: Path, where: str, filename: str, allow_outside: bool = False) -> Path:
    """The file a URDF mesh ``filename`` names: relative to the model's folder (``package://pkg/…`` is read as
    ``…`` there). A reference leaving that folder (``..``, absolute paths, ``file://``) is refused unless
    ``allow_outside``."""
    folder = path.parent.resolve()
    if filename.startswith("package://"):
        relative = filename[len("package://"):].split("/", 1)[-1]
    elif filename.startswith("file://"):
        relative = filename[len("file://"):]
    elif "://" in filename:
        raise ManipulatorFileError(path, where, f"unsupported mesh reference '{filename}' (expected a path or "
                                   "package://)")
    else:
        relative = filename
    return inside_model_folder(path, where, filename, (folder / relative).resolve(), allow_outside)


def _shape(path: Path, link_name: str, where: str, shape, pos, quat, allow_outside: bool) -> CollisionShape:
    if shape.tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise ManipulatorFileError(path, f"{where} mesh", "has no filename")
        scale = _floats(path, f"{where} mesh scale", shape.get("scale"), 3, np.ones(3))
        if not np.all(scale != 0):
            raise ManipulatorFileError(path, f"{where} mesh scale", f"expected non-zero factors, got {scale.tolist()}")
        return CollisionShape(link_name, "mesh", pos, quat, scale,
                              mesh_path=str(mesh_reference(path, f"{where} mesh", filename, allow_outside)))
    if shape.tag == "box":
        size = _positive(path, f"{where} box size", _floats(path, f"{where} box size", shape.get("size"), 3))
        return CollisionShape(link_name, "box", pos, quat, size)
    if shape.tag == "sphere":
        r = _positive(path, f"{where} sphere radius", _floats(path, f"{where} sphere radius", shape.get("radius"), 1))
        return CollisionShape(link_name, "sphere", pos, quat, np.repeat(r, 3))
    if shape.tag == "cylinder":
        r = _positive(path, f"{where} cylinder radius",
                      _floats(path, f"{where} cylinder radius", shape.get("radius"), 1))[0]
        h = _positive(path, f"{where} cylinder length",
                      _floats(path, f"{where} cylinder length", shape.get("length"), 1))[0]
        return CollisionShape(link_name, "cylinder", pos, quat, np.array([r, h, 0.0]))
    raise ManipulatorFileError(path, f"{where} <{shape.tag}>", "unsupported geometry")


def _collisions(path: Path, link_name: str, elem, allow_outside: bool) -> list[CollisionShape]:
    shapes = []
    for i, col in enumerate(elem.findall("collision")):
        where = f"link '{link_name}' collision[{i}]"
        pos, quat = _origin(path, where, col)
        geom = col.find("geometry")
        shape = None if geom is None else next(iter(geom), None)
        if shape is None:
            raise ManipulatorFileError(path, where, "has no geometry")
        shapes.append(_shape(path, link_name, where, shape, pos, quat, allow_outside))
    return shapes


def _inertial(path, link_name: str, elem) -> tuple[float, np.ndarray, np.ndarray]:
    inertial = elem.find("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    where = f"link '{link_name}' inertial"
    com, quat = _origin(path, where, inertial)
    mass_elem = inertial.find("mass")
    mass = 0.0 if mass_elem is None else _floats(path, f"{where} mass", mass_elem.get("value"), 1)[0]
    if mass < 0:
        raise ManipulatorFileError(path, f"{where} mass", f"expected a mass >= 0 kg, got {mass}")
    tensor = np.zeros((3, 3))
    inertia = inertial.find("inertia")
    if inertia is not None:
        v = {k: _floats(path, f"{where} inertia {k}", inertia.get(k), 1, [0.0])[0]
             for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]],
                           [v["ixy"], v["iyy"], v["iyz"]],
                           [v["ixz"], v["iyz"], v["izz"]]])
        if np.linalg.eigvalsh(tensor).min() < -INERTIA_TOLERANCE:
            raise ManipulatorFileError(path, f"{where} inertia", f"is not positive semi-definite (diagonal "
                                       f"{np.diag(tensor).tolist()})")
        rot = quat_to_matrix(quat)
        tensor = rot @ tensor @ rot.T
    return float(mass), com, tensor


def _limits(path, name: str, kind: str, elem) -> tuple[float, float]:
    if kind == "continuous":
        return -np.pi, np.pi
    limit = elem.find("limit")
    if limit is None:
        raise ManipulatorFileError(path, f"joint '{name}' <limit>", f"is required for a {kind} joint")
    lower = _floats(path, f"joint '{name}' limit lower", limit.get("lower"), 1, [0.0])[0]
    upper = _floats(path, f"joint '{name}' limit upper", limit.get("upper"), 1, [0.0])[0]
    if lower > upper:
        raise ManipulatorFileError(path, f"joint '{name}' limit", f"lower {lower} > upper {upper}")
    return float(lower), float(upper)


def _mimic(path, name: str, elem) -> tuple[str, float, float] | None:
    mimic = elem.find("mimic")
    if mimic is None:
        return None
    if not mimic.get("joint"):
        raise ManipulatorFileError(path, f"joint '{name}' <mimic>", "has no joint attribute")
    mult = _floats(path, f"joint '{name}' mimic multiplier", mimic.get("multiplier"), 1, [1.0])[0]
    off = _floats(path, f"joint '{name}' mimic offset", mimic.get("offset"), 1, [0.0])[0]
    return mimic.get("joint"), float(mult), float(off)


def _joint(path, elem, link_elems) -> tuple[str, str, str, np.ndarray, np.ndarray, list[Motion]]:
    """(name, parent link, child link, origin position, origin rotation, motions) of one <joint>."""
    name, kind = elem.get("name"), elem.get("type")
    if not name:
        raise ManipulatorFileError(path, "<joint>", "has no name")
    if kind not in SUPPORTED_JOINTS:
        raise ManipulatorFileError(path, f"joint '{name}'",
                                   f"type '{kind}' is not supported (expected one of {SUPPORTED_JOINTS})")
    parent, child = elem.find("parent"), elem.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise ManipulatorFileError(path, f"joint '{name}'", "needs <parent link=…> and <child link=…>")
    for end in (parent.get("link"), child.get("link")):
        if end not in link_elems:
            raise ManipulatorFileError(path, f"joint '{name}'", f"link '{end}' is not defined")
    pos, quat = _origin(path, f"joint '{name}'", elem)
    motions = []
    if kind != "fixed":
        axis_elem = elem.find("axis")
        axis = _floats(path, f"joint '{name}' axis xyz", None if axis_elem is None else axis_elem.get("xyz"), 3,
                       [1.0, 0.0, 0.0])
        lower, upper = _limits(path, name, kind, elem)
        motions.append(Motion(name, "prismatic" if kind == "prismatic" else "revolute", axis, np.zeros(3), lower,
                              upper, _mimic(path, name, elem)))
    return name, parent.get("link"), child.get("link"), pos, quat, motions


def _parse(path: Path):
    robot = read_xml(path)
    if robot.tag != "robot":
        raise ManipulatorFileError(path, f"<{robot.tag}>", "the root element of a URDF must be <robot>")
    return robot


def load_urdf(path, root: str | None = None, allow_outside: bool = False) -> Manipulator:
    """Load a URDF file. ``root`` keeps only the subtree below that link (e.g. ``"eef_link"``); collision meshes
    are read from the model's folder only, unless ``allow_outside`` (see ``mesh_reference``)."""
    path = Path(path)
    robot = _parse(path)
    link_elems = {}
    for elem in robot.findall("link"):
        name = elem.get("name")
        if not name:
            raise ManipulatorFileError(path, "<link>", "has no name")
        if name in link_elems:
            raise ManipulatorFileError(path, f"link '{name}'", "defined twice")
        link_elems[name] = elem
    incoming: dict[str, tuple] = {}
    joint_order, joint_names = [], set()
    for elem in robot.findall("joint"):
        name, parent, child, pos, quat, motions = _joint(path, elem, link_elems)
        if name in joint_names:
            raise ManipulatorFileError(path, f"joint '{name}'", "defined twice")
        if child in incoming:
            raise ManipulatorFileError(path, f"joint '{name}'", f"link '{child}' already has a parent joint")
        joint_names.add(name)
        joint_order.extend(m.name for m in motions)
        incoming[child] = (name, parent, pos, quat, motions)
    links, shapes = [], []
    for name, elem in link_elems.items():
        joint_name, parent, pos, quat, motions = incoming.get(name, ("", None, np.zeros(3),
                                                                     np.array([0.0, 0.0, 0.0, 1.0]), []))
        mass, com, inertia = _inertial(path, name, elem)
        links.append(Link(name, parent, joint_name, pos, quat, motions, mass, com, inertia))
        shapes.extend(_collisions(path, name, elem, allow_outside))
    return build_manipulator(robot.get("name") or path.stem, str(path), links, joint_order, root=root,
                             collision_shapes=shapes)


def _rpy(quat: np.ndarray) -> np.ndarray:
    r = quat_to_matrix(quat)
    pitch = np.arcsin(-np.clip(r[2, 0], -1.0, 1.0))
    if abs(r[2, 0]) < 1.0 - 1e-9:
        return np.array([np.arctan2(r[2, 1], r[2, 2]), pitch, np.arctan2(r[1, 0], r[0, 0])])
    return np.array([np.arctan2(-r[1, 2], r[1, 1]), pitch, 0.0])


def _urdf_link_names(m: Manipulator) -> list[str]:
    """One URDF link per frame: a body keeps its name, the extra frames of a multi-joint body become
    ``<body>__<joint>`` (URDF holds one joint per link)."""
    return [name.replace("/", "__") for name in m.frame_names]


def _xyz(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def to_urdf(m: Manipulator) -> str:
    """Kinematics-only URDF text of ``m`` (links, joints, limits, mimics) for tools that read URDF.

    Every frame becomes a link (the extra frames of an MJCF body with several joints too); a joint whose axis
    passes through a pivot off its frame origin becomes the joint at the pivot plus a fixed link back from it;
    a leader's own offset (MJCF ref) is folded into its origin. FK of the URDF equals FK of ``m`` on every body.
    """
    robot = ET.Element("robot", name=m.name)
    links = _urdf_link_names(m)
    ET.SubElement(robot, "link", name=links[0])
    dof_frame = m.dof_frame
    for f in range(1, m.n_frames):
        kind = {JOINT_FIXED: "fixed", JOINT_PRISMATIC: "prismatic"}.get(int(m.joint_type[f]), "revolute")
        pos, quat = m.frame_origin_pos[f], m.frame_origin_quat[f]
        pivot = m.joint_pivot[f]
        d = int(m.joint_dof[f])
        leader = kind != "fixed" and dof_frame[d] == f
        if leader and m.joint_offset[f] != 0.0:  # J(q + offset) = J(offset) J(q): a constant motion first
            offset = m.joint_offset[f]
            motion = (m.joint_axis[f] * offset, np.array([0.0, 0.0, 0.0, 1.0])) if kind == "prismatic" else \
                transform_multiply(pivot, quat_from_axis_angle(m.joint_axis[f], offset), -pivot, [0.0, 0.0, 0.0, 1.0])
            pos, quat = transform_multiply(pos, quat, *motion)
        child = links[f] if not np.any(pivot != 0.0) else f"{links[f]}__pivot"
        if child != links[f]:
            pos, quat = transform_multiply(pos, quat, pivot, [0.0, 0.0, 0.0, 1.0])
        ET.SubElement(robot, "link", name=child)
        joint = ET.SubElement(robot, "joint", name=m.frame_joint_name[f] or f"{links[f]}_joint", type=kind)
        ET.SubElement(joint, "parent", link=links[m.frame_parent[f]])
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz=_xyz(pos), rpy=_xyz(_rpy(quat)))
        if kind != "fixed":
            ET.SubElement(joint, "axis", xyz=_xyz(m.joint_axis[f]))
            ET.SubElement(joint, "limit", lower=f"{m.lower[d]:.12g}", upper=f"{m.upper[d]:.12g}", effort="0",
                          velocity="0")
            if not leader:
                ET.SubElement(joint, "mimic", joint=m.frame_joint_name[dof_frame[d]],
                              multiplier=f"{m.joint_scale[f]:.12g}",
                              offset=f"{m.joint_offset[f]:.12g}")
        if child != links[f]:
            ET.SubElement(robot, "link", name=links[f])
            back = ET.SubElement(robot, "joint", name=f"{links[f]}__pivot_back", type="fixed")
            ET.SubElement(back, "parent", link=child)
            ET.SubElement(back, "child", link=links[f])
            ET.SubElement(back, "origin", xyz=_xyz(-pivot), rpy="0 0 0")
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")
