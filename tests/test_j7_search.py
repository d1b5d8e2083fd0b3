"""The Panda's J7 search (analytic_ik._branch_search and its helpers) on functions whose roots
are known: every root found, to the last digits, and no more evaluations than the function
needs (the evaluations are counted, not timed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mciscript.planner import analytic_ik as ik

SWEEP = np.linspace(-math.pi, math.pi, ik.SWEEP_SAMPLES)
STEP = SWEEP[1] - SWEEP[0]


def search(g):
    """The roots of wrap(g) that one branch's search finds, and how many points it evaluated.
    g stands for J3's angle as a function of J7's (held angle 0); every step has a solution."""
    asked = []

    def evaluate(points, signs):
        asked.append(len(points))
        values = np.array([g(x) for x in points.tolist()])
        rows = np.zeros((len(points), 7))
        rows[:, 2], rows[:, 6] = values, points
        return ik._wrap(values), np.full(len(points), 3), rows

    def root():
        found = yield ik._ALL, [ik._branch_search(SWEEP, 0.0)]
        return found

    (rows,) = ik._run_batched(root(), [(1, 1, 1)], evaluate)
    return sorted(row[6] for row in rows), sum(asked)


def test_every_crossing_is_found_to_the_last_digits():
    roots, _ = search(lambda x: math.sin(3 * x) - 0.3)
    expected = sorted(_wrap_all([(math.asin(0.3) + 2 * math.pi * k) / 3 for k in range(3)]
                                + [(math.pi - math.asin(0.3) + 2 * math.pi * k) / 3 for k in range(3)]))
    assert roots == pytest.approx(expected, abs=1e-12)


def test_the_regula_falsi_converges_faster_than_halving():
    """Illinois on a smooth crossing: about 7 steps from an eighth of a sample's width to 1e-13
    (halving would take 30)."""
    lo, hi = np.array([0.1]), np.array([0.1 + STEP / 8])
    g = lambda x: math.tan(x - 0.1 - STEP / 21)  # noqa: E731
    run = ik._regula_falsi(lo, hi, np.array([g(0.1)]), np.array([g(hi[0])]))
    steps, value = 0, None
    try:
        while True:
            _, points = run.send(value)
            steps += 1
            f = np.array([g(x) for x in points])
            value = (f, None, None)
    except StopIteration as stop:
        lo, hi = stop.value
    assert steps <= 9
    assert abs(g((lo[0] + hi[0]) / 2)) < 1e-12


def test_a_pair_of_roots_between_two_samples_is_found_where_the_miss_dips():
    centre = SWEEP[100] + 0.4 * STEP  # two roots 0.2 degree apart, both between samples 100 and 101
    half = math.radians(0.1)
    roots, _ = search(lambda x: ((x - centre) ** 2 - half ** 2) / (1.0 + 100.0 * (x - centre) ** 2))
    assert roots == pytest.approx([centre - half, centre + half], abs=1e-9)


def test_a_gentle_crossing_is_not_looked_at_closer_all_along():
    """J3 within 0.05 rad of the held angle over the whole turn, crossing it once: the sweep,
    one close look at the crossing and the regula falsi (an earlier rule looked closer at every
    pair of samples near zero: thousands of evaluations)."""
    roots, evaluated = search(lambda x: 0.01 * (x - 0.3))
    assert roots == pytest.approx([0.3], abs=1e-12)
    assert evaluated < ik.SWEEP_SAMPLES + 40


def test_several_crossings_within_one_sample_interval_are_all_found():
    a = SWEEP[120]
    inside = [a + 0.2 * STEP, a + 0.45 * STEP, a + 0.8 * STEP]  # in three different eighths

    def g(x):
        return 1e4 * (x - inside[0]) * (x - inside[1]) * (x - inside[2]) / (1.0 + 1e4 * (x - a) ** 2)

    roots, _ = search(g)
    for r in inside:
        assert min(abs(r - x) for x in roots) < 1e-12


def _wrap_all(xs):
    return [ik._wrap(x) for x in xs]
