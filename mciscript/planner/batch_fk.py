"""Forward kinematics of many configurations at once, in numpy, for checks along a path.

Pinocchio computes one configuration per call; checking a PTP move's Cartesian
box at 41 points costs more in the Python calls around it than in the
kinematics. A serial chain of revolute joints (every shipped arm) is composed
here for all rows together: p += R t_i, R = R R_i rot(axis_i, q_i), with the
URDF's own placements and axes read from the model. Other models get None from
`chain_fk` and the caller falls back to Pinocchio.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class ChainFk:
    """The positions of a point fixed on the flange frame, for rows of joint angles (radians)."""

    def __init__(self, model: pin.Model, flange: int, placements, axes):
        self.placements = placements  # (rotation, translation) of each joint in its parent
        self.axes = axes
        frame = model.frames[flange].placement
        self.flange_rotation, self.flange_translation = frame.rotation.copy(), frame.translation.copy()

    def points(self, q: np.ndarray, point: np.ndarray) -> np.ndarray:
        """(n, 3): where `point` (flange coordinates, m) is in the base frame for each row of q."""
        n = len(q)
        r = np.broadcast_to(np.eye(3), (n, 3, 3))
        p = np.zeros((n, 3))
        for i, ((rotation, translation), axis) in enumerate(zip(self.placements, self.axes)):
            p = p + r @ translation
            r = r @ rotation @ _turns(axis, q[:, i])
        p = p + r @ self.flange_translation
        return p + r @ (self.flange_rotation @ point)


def _turns(axis, angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about axis: built directly about ±z, else by Rodrigues' formula."""
    z, K, K2 = axis
    if z:
        c, s = np.cos(angles), z * np.sin(angles)
        out = np.zeros((len(angles), 3, 3))
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
        return out
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * K2


def revolute_axis(model: pin.Model, data: pin.Data, i: int) -> np.ndarray | None:
    """Joint i's axis in its own frame, read from the model's motion (any revolute type); None
    when the joint does not turn (a prismatic one)."""
    q = np.zeros(model.nq)
    pin.forwardKinematics(model, data, q)
    before = data.oMi[i].rotation.copy()
    q[model.joints[i].idx_q] = 0.5
    pin.forwardKinematics(model, data, q)
    w = pin.log3(before.T @ data.oMi[i].rotation)
    if abs(np.linalg.norm(w) - 0.5) > 1e-9:
        return None
    return w / 0.5


def chain_fk(model: pin.Model, flange: int) -> ChainFk | None:
    """A ChainFk when the model's joints are one chain of revolute joints in q order, else None."""
    n = model.njoints - 1
    if model.nq != n or model.frames[flange].parentJoint != n:
        return None
    for i in range(1, n + 1):
        if model.parents[i] != i - 1 or model.joints[i].idx_q != i - 1:
            return None
    data = model.createData()
    placements, axes = [], []
    for i in range(1, n + 1):
        a = revolute_axis(model, data, i)
        if a is None:
            return None
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        placement = model.jointPlacements[i]
        placements.append((placement.rotation.copy(), placement.translation.copy()))
        z = 1.0 if a[2] > 1.0 - 1e-12 else -1.0 if a[2] < -1.0 + 1e-12 else 0.0
        axes.append((z, K, K @ K))
    return ChainFk(model, flange, placements, axes)
