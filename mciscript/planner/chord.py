"""Proven bounds on what a joint path does between two of its samples.

A linear move runs through its IK samples with the joints interpolated linearly
in between (paths.SampledPath), so between two samples that both lie on the
line the arm follows q(u) = q_a + u·Δq, u in [0, 1], a straight line in joint
space. For a serial chain of revolute joints these bounds hold for every u (the
derivation is in docs/controller.md, "How far a linear move strays between its
samples"):

- the control point is at most  max|p''| / 8  from the point of the chord at
  u, where |p''| <= Σ_ij |Δq_i||Δq_j| R_max(i,j) (R_j bounding its distance
  from joint j's axis on the step, joint max(i, j) the later of the two in the
  chain), and also |p''| <= (|p''(0)| + |p''(1)| + max|p'''|) / 2, with p''
  at the samples computed from their Jacobians and
  |p'''| <= Σ_ijk |Δq_i||Δq_j||Δq_k| R_max(i,j,k);
- the orientation is at most  2 asin((A + θ²) / 16)  from the slerp at u,
  θ the slerp's turn between the samples and A = S² (S = Σ|Δq_i|) or, from
  the Jacobians at the samples, a bound like the position's;
- every singular value of the flange Jacobian is within  u · Σ_i |Δq_i| w_i
  of its value at u = 0 (and likewise from u = 1), which bounds the
  manipulability from below all along.

Radians and metres, as Pinocchio's; joints in the chain's order, base first.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class SampleFacts(NamedTuple):
    """What the bounds need of a sample's flange Jacobian (Pinocchio's LOCAL frame)."""

    singular_values: list  # of the columns IK moves
    distances: list  # the flange origin's distance from each joint's axis (m)
    linear: np.ndarray  # (3, n): each joint's column, linear part, at the control point
    angular: np.ndarray  # (3, n): each joint's axis
    both: np.ndarray | None = None  # (n, 6): the columns' linear parts and axes, side by side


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
        self.order = _chain_order(len(self.lengths))

    def deviation(self, dq, turn: float, a: SampleFacts, b: SampleFacts) -> tuple[float, float]:
        """How far the control point (m) and the orientation (rad) can be from the path between
        samples a and b: the step's turns dq, the slerp's turn `turn` (rad) between them."""
        turns = [abs(v) for v in dq]
        s = sum(turns)
        products = _turn_products(np.asarray(dq), self.order)  # (shared by both samples)
        (pa, ma), (pb, mb) = _curvatures(products, a), _curvatures(products, b)
        second, third = second_and_third_moments(turns, self.step_distances(turns, a.distances, b.distances))
        # |p''| all along: by the distances alone, or exactly at the samples and within |p'''| between.
        acceleration = min(second, (pa + pb + third) / 2.0)
        # |f''| of any unit vector f fixed in the hand: its distance from every axis is at most 1.
        spread = min(s * s, (ma + mb + s**3) / 2.0)
        # f is within spread / 8 of the chord, the slerp's g within turn² / 8 of the same chord,
        # and the rotation between them turns by 2 asin(|f - g| / 2) for the worst f.
        return acceleration / 8.0, 2.0 * math.asin(min(1.0, (spread + turn * turn) / 16.0))

    def step_distances(self, turns, r_a, r_b) -> list:
        """R_j: bounds on the control point's distance from each joint's axis all along the
        step, from the flange's distances r_a, r_b at the samples. Only the joints after j move
        the flange relative to axis j, each by at most its turn times its own L, so on the step
        the distance is within half that travel of the nearer sample's."""
        beyond, later = [0.0] * len(turns), 0.0
        for j in range(len(turns) - 1, -1, -1):
            beyond[j] = later
            later += turns[j] * self.lengths[j]
        return [min(length, (ra + rb + travel) / 2.0) + self.tool
                for length, ra, rb, travel in zip(self.lengths, r_a, r_b, beyond)]

    def jacobian_drift(self, dq) -> float:
        """A bound on the change of the flange Jacobian (spectral norm) from the nearer sample to
        any point of the step."""
        return sum(abs(v) * w for v, w in zip(dq, self.drift_weights)) / 2.0


def moment(turns, distances, order: int) -> float:
    """The sum, over the ordered tuples of `order` joints, of the product of their turns times R
    of the latest joint among them: a bound on |p''| (order 2) or |p'''| (order 3), each partial
    derivative of p being a cross product of unit axes with the control point's offset from the
    latest joint's axis. Grouped by the latest joint j: (P_j^order - P_(j-1)^order) R_j, P_j the
    sum of the turns up to j."""
    bound, before = 0.0, 0.0
    for turn, r in zip(turns, distances):
        upto = before + turn
        bound += (upto**order - before**order) * r
        before = upto
    return bound


def second_and_third_moments(turns, distances) -> tuple[float, float]:
    """moment of order 2 and of order 3, in one pass (the same sums)."""
    second = third = before = 0.0
    for turn, r in zip(turns, distances):
        upto = before + turn
        second += (upto**2 - before**2) * r
        third += (upto**3 - before**3) * r
        before = upto
    return second, third


def curvatures(dq: np.ndarray, facts: SampleFacts) -> tuple[float, float]:
    """At a sample, the joints turning by dq per unit of u: |p''| of the control point, and a
    bound on |f''| for every unit vector f fixed in the hand. With c_j = Δq_j (2 Σ_(i<j) Δq_i ω_i
    + Δq_j ω_j): p'' = Σ_j c_j × v_j (v_j the linear part of joint j's column at the control
    point), and f'' = M f with M = Σ_j [c_j]× [ω_j]× = Σ_j (ω_j c_jᵀ - (c_j · ω_j) I), |M f| <= |M|
    (Frobenius)."""
    return _curvatures(_turn_products(np.asarray(dq), _chain_order(len(dq))), facts)


def _chain_order(n: int) -> np.ndarray:
    """W with W_ij = 2 for i < j, 1 for i = j, 0 below: c_j = Σ_i ω_i W_ij Δq_i Δq_j."""
    return 2.0 * np.triu(np.ones((n, n)), 1) + np.eye(n)


def _turn_products(dq: np.ndarray, order: np.ndarray) -> np.ndarray:
    """W_ij Δq_i Δq_j: the c_j of curvatures are the axes times this (c = Ω K)."""
    return np.multiply.outer(dq, dq) * order


def _curvatures(products: np.ndarray, facts: SampleFacts) -> tuple[float, float]:
    """curvatures from the step's turn products, in three small matrix products (numpy's cross
    product of 3 x n arrays cost ten times as much): with c = Ω K and G = c Vᵀ, p'' is the axial
    vector of G - Gᵀ; with A = Ω cᵀ, M = A - tr(A) I and |M|² = |A|² + tr(A)². (ndarray.dot: a
    third of the @ operator's overhead on arrays this small.)"""
    c = facts.angular.dot(products)
    if facts.both is None:
        g, a = c.dot(facts.linear.T).tolist(), c.dot(facts.angular.T).ravel().tolist()
    else:
        rows = c.dot(facts.both).tolist()  # G and Aᵀ side by side
        g, a = [row[:3] for row in rows], rows[0][3:] + rows[1][3:] + rows[2][3:]
    (g00, g01, g02), (g10, g11, g12), (g20, g21, g22) = g
    # (a is Aᵀ, row by row: the same norm and trace)
    trace = a[0] + a[4] + a[8]
    p2 = (g12 - g21) ** 2 + (g20 - g02) ** 2 + (g01 - g10) ** 2
    return math.sqrt(p2), math.sqrt(sum(v * v for v in a) + trace * trace)


def manipulability_floor(singular_values, drift: float) -> float:
    """The least sqrt(det J Jᵀ) (the product of the singular values) of any Jacobian within
    drift of one with these singular values (Weyl: each moves by at most drift)."""
    product = 1.0
    for v in singular_values:
        product *= max(v - drift, 0.0)
    return product
