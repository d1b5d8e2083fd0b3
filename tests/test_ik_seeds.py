"""The order in which IK tries its stored seeds (mciscript/planner/kinematics.py): nearest the
target first, the configurations off the wanted branch (an infinite distance) never; the first
few are put in order by a partial sort, the rest by a full one, and the order is the full sort's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mciscript.planner.kinematics import FIRST_SEEDS, _nearest_first


def full_order(distance: np.ndarray, tries: int) -> list[int]:
    return [int(i) for i in np.argsort(distance)[:tries] if math.isfinite(distance[i])]


@pytest.mark.parametrize("n", [3, FIRST_SEEDS, FIRST_SEEDS + 1, 512])
@pytest.mark.parametrize("tries", [1, FIRST_SEEDS - 1, FIRST_SEEDS, FIRST_SEEDS + 1, 12, 100, 1000])
def test_the_seeds_come_nearest_first_as_a_full_sort_gives_them(n, tries):
    rng = np.random.default_rng(n * 1000 + tries)
    for share_off_branch in (0.0, 0.5, 0.99, 1.0):
        distance = rng.random(n) * 3.0
        distance[rng.random(n) < share_off_branch] = np.inf
        assert list(_nearest_first(distance, tries)) == full_order(distance, tries)
