"""Independent float64 FK references for the tests: a plain numpy URDF walker with 4x4 matrices."""

import xml.etree.ElementTree as ET

import numpy as np


def rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def axis_angle_matrix(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def homogeneous(rot, pos):
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, pos
    return t


class UrdfReference:
    """Parses a URDF on its own and computes link world matrices for joint values by name."""

    def __init__(self, path, root=None):
        robot = ET.parse(path).getroot()
        self.joints = {}
        for j in robot.findall("joint"):
            origin = j.find("origin")
            xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            axis = j.find("axis")
            mimic = j.find("mimic")
            self.joints[j.get("name")] = {
                "type": j.get("type"), "parent": j.find("parent").get("link"), "child": j.find("child").get("link"),
                "origin": homogeneous(rpy_matrix(*rpy), xyz),
                "axis": [float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()],
                "mimic": None if mimic is None else (mimic.get("joint"), float(mimic.get("multiplier", 1)),
                                                     float(mimic.get("offset", 0))),
            }
        self.child_joint = {j["child"]: name for name, j in self.joints.items()}
        links = [l.get("name") for l in robot.findall("link")]
        self.root = root or next(l for l in links if l not in self.child_joint)

    def value(self, name, q):
        j = self.joints[name]
        if j["mimic"] is None:
            return q.get(name, 0.0)
        leader, mult, off = j["mimic"]
        return mult * self.value(leader, q) + off

    def link_matrix(self, link, q):
        if link == self.root:
            return np.eye(4)
        name = self.child_joint[link]
        j = self.joints[name]
        motion = np.eye(4)
        if j["type"] in ("revolute", "continuous"):
            motion[:3, :3] = axis_angle_matrix(j["axis"], self.value(name, q))
        elif j["type"] == "prismatic":
            motion[:3, 3] = np.asarray(j["axis"]) / np.linalg.norm(j["axis"]) * self.value(name, q)
        return self.link_matrix(j["parent"], q) @ j["origin"] @ motion


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
