"""Proven bounds on what a joint path does between two of its samples.

A linear move runs through its IK samples with the joints interpolated linearly
in between (paths.SampledPath), so between two samples that both lie on the
line the arm follows q(u) = q_a + u·Δq, u in [0, 1], a straight line in joint
space. For a serial chain of revolute joints these bounds hold for every u (the
derivation is in docs/controller.md, "How far a linear move strays between its
samples"):

- the control point is at most  Σ_ij |Δq_i||Δq_j| R_max(i,j) / 8  from the
  point of the chord at u, R_j bounding its distance from joint j's axis on
  the step (joint max(i, j) the later of the two in the chain);
- the orientation is at most  2 asin((S² + θ²) / 16)  from the slerp at u,
  with S = Σ|Δq_i| and θ the slerp's turn between the samples;
- every singular value of the flange Jacobian is within  u · Σ_i |Δq_i| w_i
  of its value at u = 0 (and likewise from u = 1), which bounds the
  manipulability from below all along.

Radians and metres, as Pinocchio's; joints in the chain's order, base first.
"""

from __future__ import annotations

import math

import numpy as np


class ChordBounds:
    """The bounds for one arm: lengths[j] bounds the flange origin's distance from joint j's
    axis, tool is the control point's distance from the flange origin, and columns are the
    Jacobian's columns whose singular values count (the joints IK moves)."""

    def __init__(self, lengths: np.ndarray, tool: float, columns):
        self.lengths = [float(v) for v in lengths]
        self.tool = tool
        flange = np.minimum.outer(lengths, lengths)  # min(L_i, L_j): the later joint's
        # |∂ column_j / ∂q_i| <= sqrt(min(L_i, L_j)² + 1) (its linear and angular parts);
        # w_i bounds the Frobenius norm of ∂J/∂q_i over the columns kept.
        self.drift_weights = [float(v) for v in np.sqrt((flange[:, columns] ** 2 + 1.0).sum(axis=1))]

    def position(self, dq, r_a, r_b) -> float:
        """m: how far the control point can be from the chord between two samples; dq the
        step's turns, r_a and r_b the flange origin's distances from each axis at the samples."""
        a = [abs(v) for v in dq]
        # Beyond each joint, how far the later joints can move the flange relative to its axis.
        beyond, later = [0.0] * len(a), 0.0
        for j in range(len(a) - 1, -1, -1):
            beyond[j] = later
            later += a[j] * self.lengths[j]
        bound, earlier = 0.0, 0.0
        for j, aj in enumerate(a):
            # On the step, the distance from axis j is within half the travel of the nearer sample's.
            r = min(self.lengths[j], (r_a[j] + r_b[j] + beyond[j]) / 2.0) + self.tool
            bound += r * aj * (aj + 2.0 * earlier)  # the pairs (i, j), i <= j, of which j is the later
            earlier += aj
        return bound / 8.0

    @staticmethod
    def orientation(dq, turn: float) -> float:
        """rad: how far the orientation can be from the slerp between the samples, which turns
        by `turn` rad."""
        s = sum(abs(v) for v in dq)
        return 2.0 * math.asin(min(1.0, (s * s + turn * turn) / 16.0))

    def jacobian_drift(self, dq) -> float:
        """A bound on the change of the flange Jacobian (spectral norm) from the nearer sample to
        any point of the step."""
        return sum(abs(v) * w for v, w in zip(dq, self.drift_weights)) / 2.0


def manipulability_floor(singular_values, drift: float) -> float:
    """The least sqrt(det J Jᵀ) (the product of the singular values) of any Jacobian within
    drift of one with these singular values (Weyl: each moves by at most drift)."""
    product = 1.0
    for v in singular_values:
        product *= max(v - drift, 0.0)
    return product
