"""Every golden program under programs/ is a test (LANGUAGE.md §8), run by the same runner as `mci test`."""

from __future__ import annotations

import os

import pytest

from mciscript.golden import find_programs, run_golden

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROGRAMS = find_programs([os.path.join(ROOT, "programs")])


def test_there_are_golden_programs():
    assert len(PROGRAMS) >= 40


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: os.path.relpath(p, os.path.join(ROOT, "programs")))
def test_golden_program(program):
    result = run_golden(program)
    if not result.passed:
        pytest.fail(f"{os.path.relpath(program, ROOT)}\n" + "\n".join(result.problems), pytrace=False)


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: os.path.relpath(p, os.path.join(ROOT, "programs")))
def test_skipping_quiet_cycles_changes_nothing_a_program_can_see(program, tmp_path):
    """On the kinematic backend with nobody watching the cycles, simulated time jumps over the
    cycles in which no motion starts or ends. With a --record watching every cycle it cannot:
    the output, the trace (every call's time) and the exit code are the same both ways."""
    from mciscript.golden import read_expectation, run_program

    options = [*read_expectation(program).options, "--backend", "kinematic", "--trace"]
    skipping = run_program(program, options)
    every_cycle = run_program(program, [*options, "--record", str(tmp_path / "every_cycle.csv")])
    assert skipping == every_cycle
