"""Closed-form IK for two 7-joint layouts, with one of the joints held: every solution, labelled by branch.

A profile picks a solver with `[ik] solver` (docs/profiles.md):

- "srs": spherical shoulder (J1..J3 axes meet in one point), elbow J4, spherical
  wrist (J5..J7 meet in one point), J3 held (the CRANE-X7). The wrist centre
  follows from the flange pose, J4 from the shoulder-wrist distance, J1 and J2
  from the wrist's direction, J5..J7 from the orientation.
- "panda": Franka's layout (J1, J2 meet in the shoulder point, J3's axis through
  it; J5, J6 meet in the wrist point; J7 offset from J6), J7 held. With J7 known
  the wrist point follows from the flange pose, J4 from the shoulder-wrist
  distance, J5 and J6 from where the shoulder lies seen from the wrist, J1..J3
  from the orientation left. This is the geometric construction of He and Liu
  (2021, "Analytical inverse kinematics for Franka Emika Panda"), here written
  with Paden-Kahan subproblems on the URDF's own joint placements. With J3
  held instead (the shipped Panda profile), J7 is searched for: the J7-held
  closed form is evaluated for many J7 angles at once, and the places where it
  puts J3 at the held angle are refined (_sweep_j7).

Each step has up to two roots: angle = phase ± acos(...). The sign of the root
is the branch ("shoulder", "elbow", "wrist"); where the two roots meet the arm
is singular. A solver gives every solution with its three signs, and the signs
of any configuration (for the feedback's structFlag), computed the same way.
The model must have the layout (checked at load); lengths and axes are read
from the URDF, nothing is hard-coded.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from mciscript.planner.batch_fk import revolute_axis
from mciscript.profile import IK_SOLVERS as SOLVERS

_TOLERANCE = 1e-9  # m, rad: how far from the layout a placement may be
SWEEP_SAMPLES = 181  # J7 angles over a turn (2 degrees apart) where J3's angle is looked at
SWEEP_REFINEMENTS = 12  # at most, regula falsi steps on each crossing (then Levenberg-Marquardt polishes if need be)
ROOT_TOLERANCE = 1e-13  # rad: J3's distance from the held angle at which a crossing is taken as found
CLOSER_LOOKS = 2  # times a steep stretch is sampled again, 8 times finer
EDGE_ROUNDS = 4  # rounds of 16 points to find where a branch ends (2 degrees / 16^4)
NEAR = 0.05  # rad: two samples this near zero on the same side are looked at closer
SCALAR_ROWS = 4  # J7 angles up to which the closed form is evaluated in plain floats, one by one
EDGE_SCALES = 20  # beyond a branch's end, samples at 2**-20 .. 1 of the way to the next


class LayoutError(ValueError):
    """The model does not have the layout the solver needs; the message says what is off."""


_EYE = np.eye(3)


def _cross(a, b) -> np.ndarray:
    """a × b of 3-vectors (np.cross costs 30 times more on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross3(a, b) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mv(A, v) -> tuple:
    """A v, A a 3x3 matrix as a row-major 9-tuple (None: the identity, in these five)."""
    if A is None:
        return v
    return (A[0] * v[0] + A[1] * v[1] + A[2] * v[2], A[3] * v[0] + A[4] * v[1] + A[5] * v[2],
            A[6] * v[0] + A[7] * v[1] + A[8] * v[2])


def _mtv(A, v) -> tuple:
    """Aᵀ v."""
    if A is None:
        return v
    return (A[0] * v[0] + A[3] * v[1] + A[6] * v[2], A[1] * v[0] + A[4] * v[1] + A[7] * v[2],
            A[2] * v[0] + A[5] * v[1] + A[8] * v[2])


def _mm(A, B) -> tuple:
    """A B of 9-tuples."""
    if A is None or B is None:
        return B if A is None else A
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def _mtm(A, B) -> tuple:
    """Aᵀ B of 9-tuples."""
    if A is None:
        return B
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (a0 * b0 + a3 * b3 + a6 * b6, a0 * b1 + a3 * b4 + a6 * b7, a0 * b2 + a3 * b5 + a6 * b8,
            a1 * b0 + a4 * b3 + a7 * b6, a1 * b1 + a4 * b4 + a7 * b7, a1 * b2 + a4 * b5 + a7 * b8,
            a2 * b0 + a5 * b3 + a8 * b6, a2 * b1 + a5 * b4 + a8 * b7, a2 * b2 + a5 * b5 + a8 * b8)


def _rot9(a, q: float) -> tuple:
    """The rotation about the unit axis a by q (Rodrigues), a 9-tuple."""
    c, s = math.cos(q), math.sin(q)
    x, y, z = a
    if x == 0.0 and y == 0.0:  # about ±z, the common case
        s *= z
        return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    if x == 0.0 and z == 0.0:  # about ±y
        s *= y
        return (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    v = 1.0 - c
    return (c + v * x * x, v * x * y - s * z, v * x * z + s * y,
            v * x * y + s * z, c + v * y * y, v * y * z - s * x,
            v * x * z - s * y, v * y * z + s * x, c + v * z * z)


def _angle_about3(a, p, q) -> float:
    """_angle_about in plain floats: the angle t with rot(a, t) p ≈ q."""
    ap, aq = _dot(a, p), _dot(a, q)
    pp = (p[0] - a[0] * ap, p[1] - a[1] * ap, p[2] - a[2] * ap)
    qp = (q[0] - a[0] * aq, q[1] - a[1] * aq, q[2] - a[2] * aq)
    return math.atan2(_dot(a, _cross3(pp, qp)), _dot(pp, qp))


def _mtv2(A, v, w) -> tuple:
    """(Aᵀ v, Aᵀ w)."""
    if A is None:
        return v, w
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    return ((a0 * v[0] + a3 * v[1] + a6 * v[2], a1 * v[0] + a4 * v[1] + a7 * v[2], a2 * v[0] + a5 * v[1] + a8 * v[2]),
            (a0 * w[0] + a3 * w[1] + a6 * w[2], a1 * w[0] + a4 * w[1] + a7 * w[2], a2 * w[0] + a5 * w[1] + a8 * w[2]))


def _transpose(A) -> tuple:
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


def _divide(a: float, b: float) -> float:
    """a / b as numpy divides (inf or NaN for b = 0, no exception)."""
    if b == 0.0:
        return math.nan if a == 0.0 or a != a else math.copysign(math.inf, a)
    return a / b


def _acos_or_nan(c: float) -> float:
    """_arccos_or_nan of one value."""
    return math.acos(min(max(c, -1.0), 1.0)) if abs(c) <= 1.0 + 1e-9 else math.nan


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class _Axis:
    """A unit axis with its Rodrigues terms precomputed: rot(q) = I + sin q K + (1 - cos q) K²."""

    __slots__ = ("a", "K", "K2", "z")

    def __init__(self, a: np.ndarray):
        self.a = a / np.linalg.norm(a)
        self.K = _skew(self.a)
        self.K2 = self.K @ self.K
        self.z = 1.0 if self.a[2] > 1.0 - 1e-15 else -1.0 if self.a[2] < -1.0 + 1e-15 else 0.0

    def rot(self, q: float) -> np.ndarray:
        if self.z:  # about ±z, the common case: one array, no sums
            c, s = math.cos(q), self.z * math.sin(q)
            return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))
        return _EYE + math.sin(q) * self.K + (1.0 - math.cos(q)) * self.K2


def _cos_sin_roots(A: float, B: float, C: float) -> list[tuple[float, int]]:
    """Angles x with A cos x + B sin x = C, each with its branch sign (+1, -1)."""
    r = math.hypot(A, B)
    if r < 1e-12:
        return []
    c = C / r
    if c > 1.0 + 1e-9 or c < -1.0 - 1e-9:
        return []
    phase = math.atan2(B, A)
    half = math.acos(max(-1.0, min(1.0, c)))
    return [(phase + half, 1), (phase - half, -1)]


def _branch_sign(A: float, B: float, x: float) -> int:
    """Which root of A cos x + B sin x = C the angle x is (the sign _cos_sin_roots gives it)."""
    return 1 if math.sin(x - math.atan2(B, A)) >= 0.0 else -1


def _angle_about(axis: _Axis, p: np.ndarray, q: np.ndarray) -> float:
    """The angle t with rot(axis, t) p ≈ q (both projected on the plane normal to the axis)."""
    a = axis.a
    pp = p - a * (a @ p)
    qp = q - a * (a @ q)
    return math.atan2(float(a @ _cross(pp, qp)), float(pp @ qp))


def _coefficients(first: _Axis, between: np.ndarray, second: _Axis, k: np.ndarray):
    """A, B, D with first.a · (between · rot(second, y) · k) = A cos y + B sin y + D."""
    a = between.T @ first.a
    b = second.a
    ak, ab, bk = float(a @ k), float(a @ b), float(b @ k)
    return ak - ab * bk, float(a @ _cross(b, k)), ab * bk


def _two_axis(first: _Axis, between: np.ndarray, second: _Axis, k: np.ndarray, m: np.ndarray):
    """Angles (x, y, sign) with rot(first, x) · between · rot(second, y) · k = m (Paden-Kahan 2)."""
    A, B, D = _coefficients(first, between, second, k)
    found = []
    for y, sign in _cos_sin_roots(A, B, float(first.a @ m) - D):
        p = between @ (second.rot(y) @ k)
        found.append((_angle_about(first, p, m), y, sign))
    return found


class ClosedFormIk:
    """The solver for one model; angles in radians, in the chain's joint order J1..J7."""

    def __init__(self, model: pin.Model, layout: str, held: int, flange: int, j4_limits=(-math.inf, math.inf)):
        if layout not in SOLVERS:
            raise LayoutError(f"unknown solver '{layout}' (known: {', '.join(SOLVERS)})")
        if model.nq != 7:
            raise LayoutError(f"the '{layout}' solver needs 7 arm joints, the model has {model.nq}")
        if layout == "srs" and held != 2:
            raise LayoutError("the 'srs' solver holds J3: redundant_joint must be 2")
        if layout == "panda" and held not in (2, 6):
            raise LayoutError("the 'panda' solver holds J3 or J7: redundant_joint must be 2 or 6")
        self.held = held
        self.sweeps = layout == "panda" and held == 2  # J3 held: J7 is searched for (slower)
        for i in range(1, 8):
            if model.parents[i] != i - 1 or model.joints[i].idx_q != i - 1:
                raise LayoutError("the arm joints must form one chain J1..J7 in the profile's order")
        if model.frames[flange].parentJoint != 7:
            raise LayoutError("the flange must be a frame on J7's link")
        self.layout = layout
        self.j4_limits = j4_limits  # radians: an elbow root outside them is dropped at once
        self.P = [model.jointPlacements[i] for i in range(1, 8)]
        self.R = [p.rotation.copy() for p in self.P]
        self.t = [p.translation.copy() for p in self.P]
        self.axes = [_Axis(a) for a in _joint_axes(model)]
        self.flange_inverse = model.frames[flange].placement.inverse()
        self._check_layout()
        # The shoulder point (fixed in the base frame) and constant vectors of the construction.
        self.shoulder = self.t[0] + self.R[0] @ self.t[1]
        self.s3 = -self.R[2].T @ self.t[2]  # the shoulder in J3's frame (on J3's axis: q3 does not move it)
        self.g = self.s3 - self.t[3]  # J4's origin to the shoulder, J3's frame
        self.forearm = self.t[4] + self.R[4] @ self.t[5]  # J4's origin to the wrist point, J4's frame
        self._k3, self._e3 = self.R[2] @ self.axes[2].a, _normal(self.axes[2].a)
        self._k7, self._e7 = self.R[6] @ self.axes[6].a, _normal(self.axes[6].a)
        self._wrist_a = self.R[5].T @ self.axes[4].a
        self._wrist_ab = float(self._wrist_a @ self.axes[5].a)
        self._shoulder_terms = _coefficients(self.axes[0], self.R[1], self.axes[1], self._k3)
        self._sweep = np.linspace(-math.pi, math.pi, SWEEP_SAMPLES)
        # Plain-float copies for the srs solver.
        self._R9 = [None if (r == _EYE).all() else tuple(r.ravel().tolist()) for r in self.R]  # None: identity
        self._t3 = [tuple(v.tolist()) for v in self.t]
        self._a3 = [tuple(a.a.tolist()) for a in self.axes]
        self._w7 = tuple((self.R[6].T @ self.t[6]).tolist())
        self._s3f = tuple(self.shoulder.tolist())
        self._forearm3 = tuple(self.forearm.tolist())
        self._srs_a = tuple((self.R[1].T @ self.axes[0].a).tolist())
        self._srs_ab = _dot(self._srs_a, self._a3[1])
        self._k7f, self._e7f = tuple(self._k7.tolist()), tuple(self._e7.tolist())
        self._wrist_srs_a = tuple((self.R[5].T @ self.axes[4].a).tolist())
        self._wrist_srs_ab = _dot(self._wrist_srs_a, self._a3[5])
        self._R6T, self._R0T = tuple(self.R[6].T.ravel().tolist()), tuple(self.R[0].T.ravel().tolist())
        self._zs = [a.z for a in self.axes]
        self._g3, self._k3f, self._e3f = tuple(self.g.tolist()), tuple(self._k3.tolist()), tuple(self._e3.tolist())
        self._wrist_a3 = tuple(self._wrist_a.tolist())
        # The A, B of the branch signs whose vector is constant (panda: the shoulder, srs: the wrist).
        self._panda_shoulder_terms = _coefficients(self.axes[0], self.R[1], self.axes[1], self._k3)[:2]
        self._srs_wrist_terms = _coefficients(self.axes[4], self.R[5], self.axes[5], self._k7)[:2]
        k, c, cb = self._k7f, self._wrist_srs_a, self._wrist_srs_ab
        self._srs_wrist_coefficients = (_dot(c, k) - cb * _dot(self._a3[5], k), _dot(c, _cross3(self._a3[5], k)),
                                        cb * _dot(self._a3[5], k))
        self._elbow_terms = (*_dot_coefficients(self.R[3].T @ self.g, self.axes[3], self.forearm),
                             float(self.g @ self.g) + float(self.forearm @ self.forearm))

    def _check_layout(self) -> None:
        t, R, ax = self.t, self.R, self.axes

        def along(v, axis: _Axis, what: str):
            if np.linalg.norm(_cross(v, axis.a)) > _TOLERANCE:
                raise LayoutError(f"the '{self.layout}' solver needs {what}")

        along(t[1], ax[0], "J2 on J1's axis")
        along(R[2].T @ t[2], ax[2], "J3's axis through J2's origin (the shoulder point)")
        if self.layout == "panda":
            if np.linalg.norm(t[5]) > _TOLERANCE:
                raise LayoutError("the 'panda' solver needs J5 and J6 to meet in one point")
            if not all(axis.z for axis in ax):
                raise LayoutError("the 'panda' solver needs every joint to turn about its frame's z axis")
            return
        along(t[3], ax[2], "J4 on J3's axis")
        along(t[5], ax[4], "J6 on J5's axis")
        along(R[6].T @ t[6], ax[6], "J7's axis through J6's origin (the wrist point)")

    # ---- the steps -----------------------------------------------------------------------------

    def _elbow(self, wrist_from_shoulder: float) -> list[tuple[float, int]]:
        """J4 from the shoulder-wrist distance d: |R4 rot(q4) f - g|² = d², i.e.
        u · rot(q4) f = (|g|² + |f|² - d²) / 2 with u = R4ᵀ g (J3's frame)."""
        A, B, D, lengths = self._elbow_terms
        lo, hi = self.j4_limits
        lo, hi = lo - 1e-9, hi + 1e-9
        return [(q4, sign) for q4, sign in _cos_sin_roots(A, B, (lengths - wrist_from_shoulder**2) / 2.0 - D)
                if lo <= q4 <= hi or lo <= q4 - 2 * math.pi <= hi or lo <= q4 + 2 * math.pi <= hi]

    def _elbow_sign(self, q4: float) -> int:
        A, B, _, _ = self._elbow_terms
        return _branch_sign(A, B, q4)

    def solve(self, flange: pin.SE3, held_angle: float, wanted=(None, None, None)) -> list[tuple[np.ndarray, tuple[int, int, int]]]:
        """Every solution (joint angles, (shoulder, elbow, wrist) signs) for the flange pose with
        the held joint at held_angle, or only those whose signs are `wanted` (None: any);
        angles in (-pi, pi], not yet checked against limits."""
        end = flange * self.flange_inverse  # J7's frame
        if self.layout == "srs":
            return self._solve_srs(end, held_angle, wanted)
        if self.held == 2:
            return self._sweep_j7(end, held_angle, wanted)
        return self._solve_panda(end, held_angle, wanted)

    def solve_lists(self, flange: pin.SE3, held_angle: float, wanted=(None, None, None)) -> list[tuple[list, tuple[int, int, int]]]:
        """solve, with each solution's angles as a list of floats (for the caller that works
        in plain floats: the srs solver makes no arrays then)."""
        if self.layout == "srs":
            return self._solve_srs_lists(flange * self.flange_inverse, held_angle, wanted)
        return [(q.tolist(), signs) for q, signs in self.solve(flange, held_angle, wanted)]

    def _solve_srs(self, end: pin.SE3, q3: float, wanted):
        """_solve_srs_lists with the angles as arrays."""
        return [(np.array(q), signs) for q, signs in self._solve_srs_lists(end, q3, wanted)]

    def _solve_srs_lists(self, end: pin.SE3, q3: float, wanted) -> list:
        """In plain floats (the math module on 3x3 matrices as 9-tuples, row-major): numpy's
        overhead on 3-vectors was most of the time. The wrist needs only two directions of the
        hand seen from J5's frame, its axis and a normal to it, so the chain J1..J5 is applied
        (transposed) to those two vectors rather than multiplied out. Angles as lists."""
        R, t, ax = self._R9, self._t3, self._a3
        E = tuple(end.rotation.ravel().tolist())
        px, py, pz = end.translation.tolist()
        w = _mv(E, self._w7)
        sx, sy, sz = self._s3f
        d = (px - w[0] - sx, py - w[1] - sy, pz - w[2] - sz)
        m1 = _mtv(R[0], d)  # the wrist centre seen from J1's frame
        r3 = _mm(R[2], _rot9(ax[2], q3))
        a1m = _dot(ax[0], m1)
        hand_axis, hand_normal = _mv(E, ax[6]), _mv(E, self._e7f)  # J7's axis and a normal, base frame
        # J1, J2: rot(a1, q1) · R2 · rot(a2, q2) · v2 = m1 (Paden-Kahan 2)
        a, b = self._srs_a, ax[1]
        ab = self._srs_ab
        A6, B6, D6 = self._srs_wrist_coefficients
        t3 = t[3]
        solutions = []
        for q4, elbow in _keep(self._elbow(math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])), wanted[1]):
            r4 = _rot9(ax[3], q4)
            u = _mv(R[3], _mv(r4, self._forearm3))
            v = _mv(r3, (t3[0] + u[0], t3[1] + u[1], t3[2] + u[2]))
            v2 = (t[2][0] + v[0], t[2][1] + v[1], t[2][2] + v[2])
            ak, bk = _dot(a, v2), _dot(b, v2)
            for q2, shoulder in _cos_sin_roots(ak - ab * bk, _dot(a, _cross3(b, v2)), a1m - ab * bk):
                if wanted[0] is not None and shoulder != wanted[0]:
                    continue
                r12 = _mm(R[1], _rot9(ax[1], q2))
                q1 = _angle_about3(ax[0], _mv(r12, v2), m1)
                # The hand's axis and normal seen from J5's frame: (R1 rot1 r12 r3 R4 r4 R5)ᵀ applied to them.
                m5, n5 = _mtv2(R[0], hand_axis, hand_normal)
                m5, n5 = _mtv2(_rot9(ax[0], q1), m5, n5)
                m5, n5 = _mtv2(r12, m5, n5)
                m5, n5 = _mtv2(r3, m5, n5)
                m5, n5 = _mtv2(R[3], m5, n5)
                m5, n5 = _mtv2(r4, m5, n5)
                m5, n5 = _mtv2(R[4], m5, n5)
                # J5, J6: rot(a5, q5) · R6 · rot(a6, q6) · k7 = m5
                for q6, wrist_sign in _cos_sin_roots(A6, B6, _dot(ax[4], m5) - D6):
                    if wanted[2] is not None and wrist_sign != wanted[2]:
                        continue
                    r56 = _mm(R[5], _rot9(ax[5], q6))
                    q5 = _angle_about3(ax[4], _mv(r56, self._k7f), m5)
                    # J7: the normal seen from J7's frame, (rot5 r56 R7)ᵀ n5
                    q7 = _angle_about3(ax[6], self._e7f, _mtv(R[6], _mtv(r56, _mtv(_rot9(ax[4], q5), n5))))
                    solutions.append(([q1, q2, q3, q4, q5, q6, q7], (shoulder, elbow, wrist_sign)))
        return solutions

    def _solve_panda(self, end: pin.SE3, q7: float, wanted):
        R, t, ax = self.R, self.t, self.axes
        r6 = end.rotation @ ax[6].rot(q7).T @ R[6].T
        wrist = end.translation - r6 @ t[6]
        s6 = r6.T @ (self.shoulder - wrist)  # the shoulder seen from J6's frame
        solutions = []
        for q4, elbow in _keep(self._elbow(float(np.linalg.norm(s6))), wanted[1]):
            r4 = R[3] @ ax[3].rot(q4)
            m = R[4].T @ (r4.T @ self.g - t[4])
            for q5, q6, wrist_sign in _keep(_two_axis(ax[4], R[5], ax[5], s6, m), wanted[2], 2):
                M = R[0].T @ r6 @ (r4 @ R[4] @ ax[4].rot(q5) @ R[5] @ ax[5].rot(q6)).T
                for q1, q2, shoulder in _keep(_two_axis(ax[0], R[1], ax[1], self._k3, M @ ax[2].a), wanted[0], 2):
                    rest = (ax[0].rot(q1) @ R[1] @ ax[1].rot(q2) @ R[2]).T @ M
                    q3 = _angle_about(ax[2], self._e3, rest @ self._e3)
                    solutions.append((np.array([q1, q2, q3, q4, q5, q6, q7]), (shoulder, elbow, wrist_sign)))
        return solutions

    # ---- the Panda with J3 held: J7 swept ------------------------------------------------------------

    def _panda_over_j7(self, end: pin.SE3, q7: np.ndarray, signs) -> np.ndarray:
        """The closed form with J7 held, for an array of J7 angles at once, on one branch:
        rows of seven angles, NaN where that branch has no solution."""
        R, t, ax = self.R, self.t, self.axes
        shoulder_sign, elbow_sign, wrist_sign = signs
        r6 = end.rotation @ _rot_z(-q7, ax[6].z) @ R[6].T
        wrist = end.translation - r6 @ t[6]
        s6 = (r6.transpose(0, 2, 1) @ (self.shoulder - wrist)[:, :, None])[:, :, 0]
        A, B, D, lengths = self._elbow_terms
        c = ((lengths - (s6 * s6).sum(axis=1)) / 2.0 - D) / math.hypot(A, B)
        q4 = math.atan2(B, A) + elbow_sign * _arccos_or_nan(c)
        r4 = R[3] @ _rot_z(q4, ax[3].z)
        m = (r4.transpose(0, 2, 1) @ self.g - t[4]) @ R[4]
        # J5, J6: rot(a5, q5) · R6 · rot(a6, q6) · s6 = m
        a, b, ab = self._wrist_a, ax[5].a, self._wrist_ab
        bk = s6 @ b
        A6 = s6 @ a - ab * bk
        B6 = _cross_rows(b, s6) @ a
        q6 = np.arctan2(B6, A6) + wrist_sign * _arccos_or_nan((m @ ax[4].a - ab * bk) / np.hypot(A6, B6))
        r56 = R[5] @ _rot_z(q6, ax[5].z)
        p = (r56 @ s6[:, :, None])[:, :, 0]
        q5 = _angles_about_z(p, m, ax[4].z)
        chain = r4 @ R[4] @ _rot_z(q5, ax[4].z) @ r56
        M = R[0].T @ r6 @ chain.transpose(0, 2, 1)
        # J1, J2: rot(a1, q1) · R2 · rot(a2, q2) · k3 = M a3
        A2, B2, D2 = self._shoulder_terms
        target = M @ ax[2].a
        q2 = math.atan2(B2, A2) + shoulder_sign * _arccos_or_nan((target @ ax[0].a - D2) / math.hypot(A2, B2))
        r12 = R[1] @ _rot_z(q2, ax[1].z)
        p = r12 @ self._k3
        q1 = _angles_about_z(p, target, ax[0].z)
        upto3 = _rot_z(q1, ax[0].z) @ r12 @ R[2]
        e3 = (upto3.transpose(0, 2, 1) @ (M @ self._e3)[:, :, None])[:, :, 0]
        e0, e1 = float(self._e3[0]), float(self._e3[1])  # (the angle from the constant e3 to each row's)
        q3 = ax[2].z * np.arctan2(e0 * e3[:, 1] - e1 * e3[:, 0], e0 * e3[:, 0] + e1 * e3[:, 1])
        out = np.empty((len(q7), 7))
        out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4], out[:, 5], out[:, 6] = q1, q2, q3, q4, q5, q6, q7
        return out

    def _panda_at(self, E: tuple, p: tuple, q7: float, signs) -> list:
        """_panda_over_j7 for one J7 angle, in plain floats (E: J7's frame's rotation as a
        9-tuple, p its origin); the same steps, so the same angles up to rounding."""
        R, ax, z = self._R9, self._a3, self._zs
        shoulder_sign, elbow_sign, wrist_sign = signs
        r6 = _mm(_mm(E, _rot9(ax[6], -q7)), self._R6T)
        w = _mv(r6, self._t3[6])
        sh = self._s3f
        s6 = _mtv(r6, (sh[0] - (p[0] - w[0]), sh[1] - (p[1] - w[1]), sh[2] - (p[2] - w[2])))
        A, B, D, lengths = self._elbow_terms
        q4 = math.atan2(B, A) + elbow_sign * _acos_or_nan(((lengths - _dot(s6, s6)) / 2.0 - D) / math.hypot(A, B))
        r4 = _mm(R[3], _rot9(ax[3], q4))
        g = _mtv(r4, self._g3)
        t4 = self._t3[4]
        m = _mtv(R[4], (g[0] - t4[0], g[1] - t4[1], g[2] - t4[2]))
        a, b, ab = self._wrist_a3, ax[5], self._wrist_ab
        bk = _dot(s6, b)
        A6 = _dot(s6, a) - ab * bk
        B6 = _dot(_cross3(b, s6), a)
        q6 = math.atan2(B6, A6) + wrist_sign * _acos_or_nan(_divide(_dot(m, ax[4]) - ab * bk, math.hypot(A6, B6)))
        r56 = _mm(R[5], _rot9(ax[5], q6))
        p5 = _mv(r56, s6)
        q5 = z[4] * math.atan2(p5[0] * m[1] - p5[1] * m[0], p5[0] * m[0] + p5[1] * m[1])
        chain = _mm(_mm(_mm(r4, R[4]), _rot9(ax[4], q5)), r56)
        M = _mm(_mm(self._R0T, r6), _transpose(chain))
        A2, B2, D2 = self._shoulder_terms
        target = _mv(M, ax[2])
        q2 = math.atan2(B2, A2) + shoulder_sign * _acos_or_nan((_dot(target, ax[0]) - D2) / math.hypot(A2, B2))
        r12 = _mm(R[1], _rot9(ax[1], q2))
        p1 = _mv(r12, self._k3f)
        q1 = z[0] * math.atan2(p1[0] * target[1] - p1[1] * target[0], p1[0] * target[0] + p1[1] * target[1])
        e3 = _mtv(_mm(_mm(_rot9(ax[0], q1), r12), R[2]), _mv(M, self._e3f))
        e0, e1 = self._e3f[0], self._e3f[1]
        q3 = z[2] * math.atan2(e0 * e3[1] - e1 * e3[0], e0 * e3[0] + e1 * e3[1])
        return [q1, q2, q3, q4, q5, q6, q7]

    def _sweep_j7(self, end: pin.SE3, q3: float, wanted):
        """J3 held: the J7 angles where a J7-held branch puts J3 at q3. J7 is sampled over a
        turn; each crossing is refined by regula falsi, each end of a branch (where it meets
        its sibling, the arm singular) is found by bisection and looked at too. The search of
        each branch is a generator (_branch_search) that asks for evaluations; _run_batched
        makes all the pending ones of every branch and every close look in one call of the
        closed form, and the solutions come out in branch order, as one branch after another
        would give them."""
        branches = _branches(wanted)

        E, p = tuple(end.rotation.ravel().tolist()), tuple(end.translation.tolist())

        def evaluate(q7s, signs):
            if len(q7s) <= SCALAR_ROWS:  # (numpy's overhead on a few rows is most of the time)
                rows = np.array([self._panda_at(E, p, q7, sign) for q7, sign in zip(q7s.tolist(), signs.tolist())])
            else:
                rows = self._panda_over_j7(end, q7s, signs.T)
            steps = (~np.isnan(rows[:, 3])).astype(int) + ~np.isnan(rows[:, 5]) + ~np.isnan(rows[:, 1])
            return _wrap(rows[:, 2] - q3), steps, rows

        def root():
            found = yield _ALL, [_branch_search(self._sweep, q3) for _ in branches]
            return found

        tasks = root()
        solutions = []
        for signs, rows in zip(branches, _run_batched(tasks, branches, evaluate)):
            for row in rows:
                solutions.append((row, signs))
        return solutions

    # ---- the branch of a configuration ------------------------------------------------------------

    def signs(self, q) -> tuple[int, int, int]:
        """(shoulder, elbow, wrist) signs of a configuration, as solve labels its solutions; in
        plain floats (it runs for every candidate and every feedback pose)."""
        q = [float(v) for v in q]
        elbow = self._elbow_sign(q[3])
        if self.layout == "srs":
            v = self._srs_shoulder_to_wrist(q[2], q[3])
            a, b, ab = self._srs_a, self._a3[1], self._srs_ab
            shoulder = _branch_sign(_dot(a, v) - ab * _dot(b, v), _dot(a, _cross3(b, v)), q[1])
            return shoulder, elbow, _branch_sign(*self._srs_wrist_terms, q[5])
        shoulder = _branch_sign(*self._panda_shoulder_terms, q[1])
        s6 = self._shoulder_from_j6(q)
        a, b, ab = self._wrist_a3, self._a3[5], self._wrist_ab
        return shoulder, elbow, _branch_sign(_dot(a, s6) - ab * _dot(b, s6), _dot(a, _cross3(b, s6)), q[5])

    def _srs_shoulder_to_wrist(self, q3: float, q4: float) -> tuple:
        """The shoulder-to-wrist vector in J2's frame (srs)."""
        R, t, ax = self._R9, self._t3, self._a3
        u = _mv(R[3], _mv(_rot9(ax[3], q4), self._forearm3))
        v = _mv(R[2], _mv(_rot9(ax[2], q3), (t[3][0] + u[0], t[3][1] + u[1], t[3][2] + u[2])))
        return (t[2][0] + v[0], t[2][1] + v[1], t[2][2] + v[2])

    def _shoulder_from_j6(self, q) -> tuple:
        """The shoulder point seen from J6's frame for the first six joint angles (panda)."""
        R, t, ax = self._R9, self._t3, self._a3
        r, p = None, (0.0, 0.0, 0.0)
        for i in range(6):
            step = _mv(r, t[i])
            p = (p[0] + step[0], p[1] + step[1], p[2] + step[2])
            r = _mm(_mm(r, R[i]), _rot9(ax[i], q[i]))
        sh = self._s3f
        return _mtv(r, (sh[0] - p[0], sh[1] - p[1], sh[2] - p[2]))


def _branches(wanted):
    """Every (shoulder, elbow, wrist) sign triple that fits wanted (None: either)."""
    choices = [(w,) if w is not None else (1, -1) for w in wanted]
    return [(a, b, c) for a in choices[0] for b in choices[1] for c in choices[2]]


def _wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def _arccos_or_nan(c: np.ndarray) -> np.ndarray:
    """arccos where |c| <= 1 (rounding allowed), NaN where the step has no root."""
    return np.arccos(np.where(np.abs(c) <= 1.0 + 1e-9, np.minimum(np.maximum(c, -1.0), 1.0), np.nan))


def _rot_z(q: np.ndarray, z: float) -> np.ndarray:
    """Rotations about ±z (z = 1 or -1) by each angle of q: shape (n, 3, 3)."""
    c, s = np.cos(q), z * np.sin(q)
    out = np.zeros((len(q), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1], out[:, 2, 2] = c, -s, s, c, 1.0
    return out


def _angles_about_z(p: np.ndarray, q: np.ndarray, z: float) -> np.ndarray:
    """For each row, the angle about ±z that turns p's xy projection onto q's."""
    return z * np.arctan2(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0], p[:, 0] * q[:, 0] + p[:, 1] * q[:, 1])


def _cross_rows(b: np.ndarray, k: np.ndarray) -> np.ndarray:
    """b × each row of k."""
    out = np.empty((len(k), 3))
    out[:, 0], out[:, 1], out[:, 2] = b[1] * k[:, 2] - b[2] * k[:, 1], b[2] * k[:, 0] - b[0] * k[:, 2], b[0] * k[:, 1] - b[1] * k[:, 0]
    return out


_EVAL, _ALL = 0, 1  # what a search generator asks for: (_EVAL, points) or (_ALL, [child generators])


def _run_batched(root, branches, evaluate) -> list:
    """Run root, a generator of the J7 search; each of root's children searches one branch
    (branches[i]) and its own children inherit it. A generator yields (_EVAL, points) and is
    sent (f, steps, rows) of those points, or (_ALL, generators) and is sent their results in
    order. Every pending evaluation of every generator is made in one call of evaluate
    (points, a row of branch signs per point); the closed form works row by row, so each
    answer is the same as its own call would give."""
    ready = [(root, None, None, None, None)]  # (generator, value to send, parent, slot, branch)
    parents: dict[int, list] = {}  # id(parent generator) -> [results, pending, its parent, slot, branch]
    while True:
        asks = []
        while ready:
            gen, value, parent, slot, branch = ready.pop()
            try:
                kind, payload = gen.send(value)
            except StopIteration as stop:
                if parent is None:
                    return stop.value
                entry = parents[id(parent)]
                entry[0][slot] = stop.value
                entry[1] -= 1
                if entry[1] == 0:
                    del parents[id(parent)]
                    ready.append((parent, entry[0], entry[2], entry[3], entry[4]))
                continue
            if kind == _EVAL:
                asks.append((gen, payload, parent, slot, branch))
            elif not payload:
                ready.append((gen, [], parent, slot, branch))
            else:
                parents[id(gen)] = [[None] * len(payload), len(payload), parent, slot, branch]
                for i, child in enumerate(payload):
                    ready.append((child, None, gen, i, i if branch is None else branch))
        if not asks:
            raise RuntimeError("the J7 search stalled")  # (cannot happen: a generator waits on an evaluation or on children)
        points = np.concatenate([a[1] for a in asks])
        signs = np.repeat(np.array([branches[a[4]] for a in asks], dtype=float), [len(a[1]) for a in asks], axis=0)
        f, steps, rows = evaluate(points, signs)
        at = 0
        for gen, payload, parent, slot, branch in asks:
            n = len(payload)
            ready.append((gen, (f[at:at + n], steps[at:at + n], rows[at:at + n]), parent, slot, branch))
            at += n


def _branch_search(sweep: np.ndarray, q3: float):
    """The J7 search of one branch (a generator for _run_batched): the rows of its solutions."""
    f, steps, _ = yield _EVAL, sweep
    brackets = yield from _crossings(sweep, f, steps, 0)
    if not brackets:
        return []
    lo, hi, f_lo, f_hi = (np.array(column) for column in zip(*brackets))
    lo, hi = yield from _regula_falsi(lo, hi, f_lo, f_hi)
    _, _, found = yield _EVAL, (lo + hi) / 2
    found = found[~np.isnan(found).any(axis=1)]
    for row in found:
        row[2] = q3
    return list(found)


def _crossings(x: np.ndarray, f: np.ndarray, steps: np.ndarray, depth: int):
    """Intervals of x where the wrapped angle f crosses zero; steps counts the closed form's
    steps that have a solution (3: f is defined). Neighbours of opposite sign are one, unless
    the branch has a gap between them; a jump by more than pi/2 (a wrap-around, or a crossing
    too steep to tell) and a near miss (both within NEAR of zero) are sampled again 8 times
    finer. Where a step gains or loses its solution (a branch's end: two branches meet, the
    J7-held arm singular) the place is found by bisection and the stretch beyond it sampled
    at distances halving down to a millionth, for the angle changes as the square root of
    the distance there, and a branch may exist only for a hundredth of a degree. A generator
    for _run_batched: every close look of the level is asked for at once."""
    xs, fs, ss = x.tolist(), f.tolist(), steps.tolist()
    parts: list = []  # a list of brackets, or the index of a child's result
    children = []
    for i in _worth_a_look(f, steps, depth) if len(xs) > 24 else range(len(xs) - 1):
        a, b = fs[i], fs[i + 1]
        if ss[i] == ss[i + 1] == 3:
            steep = abs(a - b) >= math.pi / 2
            if (a <= 0.0) != (b <= 0.0) and not steep:
                if depth >= CLOSER_LOOKS:
                    parts.append([(xs[i], xs[i + 1], a, b)])
                    continue
                parts.append(len(children))
                children.append(_bracket_or_closer(xs[i], xs[i + 1], a, b, depth))
            elif (steep or max(abs(a), abs(b)) < NEAR and _dips(fs, ss, i)) and depth < CLOSER_LOOKS:
                parts.append(len(children))
                children.append(_closer(xs[i], xs[i + 1], depth))
        elif ss[i] != ss[i + 1] and depth < CLOSER_LOOKS + 2:
            parts.append(len(children))
            children.append(_across_an_end(xs[i], xs[i + 1], depth))
    results = (yield _ALL, children) if children else []
    found = []
    for part in parts:
        found += results[part] if isinstance(part, int) else part
    return found


def _dips(f: list, steps: list, i: int) -> bool:
    """Whether f, on the same side of zero at samples i and i + 1, may touch zero between them:
    two roots between two samples make f turn back inside the interval, so along the samples
    |f| comes down into it and goes up out of it, on the same side (a neighbour beyond the
    ends or without a value does not rule it out). A stretch that only nears a crossing next
    to it does not dip."""
    def no_lower(j: int, k: int) -> bool:  # the neighbour j of sample k
        if j < 0 or j >= len(f) or steps[j] != 3:
            return True
        return (f[j] <= 0.0) == (f[k] <= 0.0) and abs(f[j]) >= abs(f[k])
    return no_lower(i - 1, i) and no_lower(i + 2, i + 1)


def _worth_a_look(f: np.ndarray, steps: np.ndarray, depth: int) -> list:
    """The intervals i of a long sample where _crossings may act, in order (all at once in
    numpy; it decides on each as before): a crossing, a steep or near stretch, a step gaining
    or losing its solution, or a NaN where all three steps have one."""
    a, b = f[:-1], f[1:]
    s_a, s_b = steps[:-1], steps[1:]
    with np.errstate(invalid="ignore"):
        steep = np.abs(a - b) >= math.pi / 2
        look = ((a <= 0.0) != (b <= 0.0)) & ~steep
        if depth < CLOSER_LOOKS:
            look |= steep | (np.maximum(np.abs(a), np.abs(b)) < NEAR)
        look |= np.isnan(a) | np.isnan(b)
        look &= (s_a == 3) & (s_b == 3)
        if depth < CLOSER_LOOKS + 2:
            look |= s_a != s_b
    return np.flatnonzero(look).tolist()


_STEPS = {n: np.arange(float(n)) for n in (9, 17)}


def _linspace(a: float, b: float, n: int) -> np.ndarray:
    """np.linspace(a, b, n) as numpy computes it (i * step + a, the last b), without its overhead."""
    y = _STEPS[n] * ((b - a) / (n - 1)) + a
    y[-1] = b
    return y


def _bracket_or_closer(a: float, b: float, f_a: float, f_b: float, depth: int):
    """A crossing between a and b: the eighths of it where the sign changes (brackets for the
    regula falsi, with the values at their ends), or closer looks where the branch has a gap."""
    inner = _linspace(a, b, 9)
    values, inner_steps, _ = yield _EVAL, inner
    if (inner_steps < 3).any():  # a gap in the branch: two ends inside
        return (yield from _crossings(inner, values, inner_steps, depth + 1))
    xs, fs = inner.tolist(), values.tolist()
    found = [(xs[k], xs[k + 1], fs[k], fs[k + 1]) for k in range(8)
             if (fs[k] <= 0.0) != (fs[k + 1] <= 0.0) and abs(fs[k] - fs[k + 1]) < math.pi / 2]
    return found or [(a, b, f_a, f_b)]


def _closer(a: float, b: float, depth: int):
    inner = _linspace(a, b, 9)
    values, inner_steps, _ = yield _EVAL, inner
    return (yield from _crossings(inner, values, inner_steps, depth + 1))


def _across_an_end(a: float, b: float, depth: int):
    """Between a and b some step gains or loses its solution: find the first place from a
    (bisection), sample the side with more steps at distances halving away from it, and go
    on from there to b (there may be more: a branch can exist for a hundredth of a degree)."""
    inside, outside = a, b
    for _ in range(EDGE_ROUNDS):
        points = _linspace(inside, outside, 17)
        _, point_steps, _ = yield _EVAL, points
        last = int(np.argmax(point_steps != point_steps[0])) - 1
        inside, outside = points[last], points[last + 1]
        steps_in, steps_out = point_steps[last], point_steps[last + 1]
    if steps_out > steps_in:
        near, far = outside, b
    else:
        near, far = inside, a
    beyond = near + (far - near) * 2.0 ** -np.arange(EDGE_SCALES, -1, -1)
    beyond = np.concatenate(([near], beyond))
    rest = _linspace(outside, b, 9)
    values, point_steps, _ = yield _EVAL, np.concatenate((beyond, rest))
    n = len(beyond)
    found = yield _ALL, [_crossings(beyond, values[:n], point_steps[:n], depth + 1),
                         _crossings(rest, values[n:], point_steps[n:], depth + 1)]
    return found[0] + found[1]


def _regula_falsi(lo: np.ndarray, hi: np.ndarray, f_lo: np.ndarray, f_hi: np.ndarray):
    """Narrow every bracket [lo, hi] of a sign change at once, f_lo and f_hi the values at its
    ends (Illinois: the end kept twice in a row has its value halved, so the steps converge
    superlinearly, not by halves); a bracket whose step lands within ROOT_TOLERANCE of zero
    shrinks to that point."""
    swap = lo > hi  # (the samples beyond a branch's end run either way)
    lo, hi, f_lo, f_hi = np.where(swap, hi, lo), np.where(swap, lo, hi), np.where(swap, f_hi, f_lo), np.where(swap, f_lo, f_hi)
    kept_lo = kept_hi = np.zeros(len(lo), dtype=bool)  # which end the last step kept
    for _ in range(SWEEP_REFINEMENTS):
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        mid = np.where(np.isfinite(mid) & (mid > lo) & (mid < hi), mid, (lo + hi) / 2)
        f_mid, _, _ = yield _EVAL, mid
        done = np.abs(f_mid) < ROOT_TOLERANCE  # (False for NaN: a gap in the branch)
        f_mid = np.where(np.isnan(f_mid), 0.0, f_mid)
        left = (f_mid <= 0.0) == (f_lo <= 0.0)  # the root is right of mid: lo moves, hi is kept
        f_hi = np.where(left & kept_hi, f_hi / 2, f_hi)
        f_lo = np.where(~left & kept_lo, f_lo / 2, f_lo)
        lo, f_lo = np.where(left | done, mid, lo), np.where(left, f_mid, f_lo)
        hi, f_hi = np.where(left & ~done, hi, mid), np.where(left, f_hi, f_mid)
        kept_lo, kept_hi = ~left, left
        if float(np.max(hi - lo)) < 1e-10:
            break
    return lo, hi


def _keep(roots, sign, at: int = 1):
    """The roots whose branch sign (element `at`) is `sign`; all for None."""
    return roots if sign is None else [r for r in roots if r[at] == sign]


def _dot_coefficients(u: np.ndarray, axis: _Axis, f: np.ndarray):
    """A, B, D with u · rot(axis, x) f = A cos x + B sin x + D."""
    a = axis.a
    ua, af = float(u @ a), float(a @ f)
    return float(u @ f) - ua * af, float(u @ _cross(a, f)), ua * af


def _normal(a: np.ndarray) -> np.ndarray:
    """A unit vector normal to a."""
    e = _cross(a, [1.0, 0.0, 0.0])
    if np.linalg.norm(e) < 0.5:
        e = _cross(a, [0.0, 1.0, 0.0])
    return e / np.linalg.norm(e)


def _joint_axes(model: pin.Model) -> list[np.ndarray]:
    """Each arm joint's axis in its own frame, read from the model's motion (any revolute type)."""
    data = model.createData()
    axes = []
    for i in range(1, 8):
        axis = revolute_axis(model, data, i)
        if axis is None:
            raise LayoutError(f"J{i} is not a revolute joint")
        axes.append(axis)
    return axes
