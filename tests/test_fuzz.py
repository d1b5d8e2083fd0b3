"""The fuzz campaign of bench/fuzz.py, at a small fixed-seed budget, and its oracle tested on itself.

About 300 inputs of each kind (grammar-generated, mutated programs/ files,
raw bytes), each through `mci check` and `mci run --backend kinematic
--step-budget N`: each must exit 0, or 1 or 3 with a located error, and never
with an internal error, a traceback or a hang. A failure names the input, so
that `python bench/fuzz.py --seed SEED --replay KIND:INDEX` shows it again.
The long campaigns run the same code: `python bench/fuzz.py --inputs N --seed S`.

A hang is a command that makes no progress (no step, no simulated time) in a
tick of a CPU-time timer; no verdict here depends on the wall clock, so a
loaded machine gives the same ones as an idle one. The ticks are generous
(TICK seconds of CPU time) so that a slower machine does too.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, Phase, given, settings

from tests.fuzz_strategies import F, programs
from mciscript import checker
from mciscript.commands import COMMANDS

SEED = 20261212
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PER_KIND = 300
TICK = 30.0  # CPU seconds without progress before a command is a hang: only a real hang gets there
SLOW_LIMIT = 300.0  # CPU seconds of a command that keeps progressing


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    work = tmp_path_factory.mktemp("fuzz")
    with F.Harness(str(work), step_budget=1000, timeout=TICK, slow_limit=SLOW_LIMIT) as h:
        yield h


def _report(summary) -> str:
    lines = []
    for f in summary.failures.values():
        kind, index = f.shortest[1].split(":")
        lines.append(f"[{f.count}] {f.key}\n    python bench/fuzz.py --seed {summary.seed} --replay {kind}:{index}\n"
                     + "\n".join("    " + line for line in f.detail.splitlines()[-8:]))
    return "\n".join(lines)


@pytest.mark.parametrize("kind", F.KINDS)
def test_fixed_seed_budget_finds_no_failure(harness, kind, tmp_path):
    summary = F.fuzz(PER_KIND, SEED, kinds=(kind,), harness=harness, out=str(tmp_path / "failures"), keep=3)
    assert summary.total == PER_KIND
    assert not summary.failures, f"{kind}: {len(summary.failures)} distinct failures\n" + _report(summary)


# No shrinking: CI stays fast when a crash is found; bench/fuzz.py --minimize FILE shrinks one.
@settings(max_examples=120, derandomize=True, database=None, deadline=None, phases=[Phase.explicit, Phase.generate],
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large])
@given(text=programs())
def test_programs_from_the_grammar_strategies_never_crash(harness, text):
    outcome = harness.run("fuzz.mci", text.encode("utf-8"))
    assert outcome.key is None, f"{outcome.key}\n{outcome.detail}"


# ---- the generators -------------------------------------------------------------------------------


def test_inputs_depend_only_on_seed_kind_and_index():
    a, b = F.Inputs(7), F.Inputs(7)
    for kind in F.KINDS:
        assert [a.make(kind, i) for i in range(20)] == [b.make(kind, i) for i in range(20)]
    assert a.make("grammar", 1) != F.Inputs(8).make("grammar", 1)


def test_grammar_programs_mostly_pass_the_checker_and_call_every_command():
    inputs = F.Inputs(SEED)
    texts = [inputs.make("grammar", i)[1].decode() for i in range(400)]
    from mciscript.source import Source

    accepted = sum(not checker.analyse(Source("fuzz.mci", t), ".")[2] for t in texts)
    assert accepted >= 0.6 * len(texts)  # most reach the interpreter
    called = {name for name in COMMANDS if any(name in t for t in texts)}
    assert called == set(COMMANDS)


def test_mutation_starts_from_every_program():
    seeds = F.load_seeds()
    assert len(seeds) == len(list(F.PROGRAMS_DIR.rglob("*.mci")))
    inputs = F.Inputs(SEED)
    names = {inputs.make("mutation", i)[0] for i in range(3000)}
    names = {name[1:] if name.startswith("m_") else name for name in names}  # helpers run as m_NAME
    assert names == {s.name for s in seeds}


# ---- the oracle, on inputs and faults whose outcome is known ---------------------------------------------


def test_clean_runs_and_located_errors_pass(harness):
    for text in ("servoON\nprint 1 + 1\n", "print 1 / 0\n", "movePTPJointAbz [0]\n", "x = (\n", b"\xff\xfe".decode("latin-1"),
                 "repeat 5000 { x = 1 }\n"):
        outcome = harness.run("fuzz.mci", text.encode("latin-1") if "\xff" in text else text.encode())
        assert outcome.key is None, (text, outcome.key, outcome.detail)


def test_an_exception_inside_mciscript_is_grouped_by_type_and_function(harness, monkeypatch):
    from mciscript.controller.clock import SimulatedClock

    def broken(self, seconds):
        raise ZeroDivisionError("injected")

    monkeypatch.setattr(SimulatedClock, "wait", broken)
    outcome = harness.run("fuzz.mci", b"print 1\nwait 0.5\n")
    assert outcome.key == "ZeroDivisionError in mciscript.interpreter.wait"
    assert outcome.results[1].code == 70


def _run_cpu_seconds(folder, data: bytes, **options) -> float:
    """The CPU time `mci run` takes on this machine for `data` (a second run: imports and caches warm).
    The timer's tick in the tests below is a fraction of it, so their verdicts hold on any machine."""
    with F.Harness(str(folder), timeout=1e6, **options) as h:
        h.run("fuzz.mci", data)
        return h.run("fuzz.mci", data).results[1].cpu_seconds


def test_a_run_that_does_not_end_is_a_hang(tmp_path, monkeypatch):
    from mciscript.controller.clock import SimulatedClock

    tick = 4 * _run_cpu_seconds(tmp_path, b"servoON\n") + 0.01

    def stuck(self, *args, **kwargs):
        while True:  # no step, no simulated time
            pass

    monkeypatch.setattr(SimulatedClock, "drain", stuck)
    with F.Harness(str(tmp_path), timeout=tick) as h:
        outcome = h.run("fuzz.mci", b"servoON\n")
    assert outcome.key is not None and outcome.key.startswith("hang in run: mciscript.cli."), (outcome.key, outcome.detail)
    assert "no step and no simulated time passed" in outcome.detail


def test_a_run_blocked_off_the_cpu_is_caught_by_the_wall_clock_safety_net(tmp_path, monkeypatch):
    import time

    from mciscript.controller.clock import SimulatedClock

    def blocked(self, *args, **kwargs):
        while True:  # uses no CPU time: only the wall clock sees it
            time.sleep(1)

    monkeypatch.setattr(SimulatedClock, "drain", blocked)
    with F.Harness(str(tmp_path), wall_limit=0.5) as h:
        outcome = h.run("fuzz.mci", b"servoON\n")
    assert outcome.key is not None and outcome.key.startswith("blocked in run: mciscript.cli."), outcome.key
    assert F.category(outcome.key) == "hang"


def test_long_simulated_waits_are_not_hangs(tmp_path):
    """Ten simulated minutes of waiting: on the kinematic backend, with nobody watching the
    cycles, simulated time jumps over them (docs/controller.md), so this is neither a hang nor slow."""
    with F.Harness(str(tmp_path), time_limit=None) as h:
        outcome = h.run("fuzz.mci", b"wait 300\nwait 300\n")
    assert outcome.key is None and not outcome.slow, (outcome.key, outcome.detail)


def test_an_endless_loop_of_moves_within_the_step_budget_is_slow_not_a_hang(tmp_path):
    # A mutation of programs/errors/time_limit.mci (a `while` of moves that only the step budget or
    # the time limit ends; mutation:273 of this seed when it was found, an index that moves as
    # programs are added) was a "flaky hang" when the verdict was 5 s of wall time and the machine
    # was busy. The program itself is that loop.
    name = "time_limit.mci"
    with open(os.path.join(ROOT, "programs", "errors", name), "rb") as f:
        data = f.read()
    assert b"while true" in data
    with F.Harness(str(tmp_path), timeout=1e6) as h:
        h.run(name, data)
        tick = h.run(name, data).results[1].cpu_seconds / 8
    with F.Harness(str(tmp_path), timeout=tick) as h:
        outcome = h.run(name, data)
    assert outcome.key is None and outcome.slow, (outcome.key, outcome.detail)
    assert outcome.results[1].code == 1 and " is used up" in outcome.results[1].stderr


def test_a_run_that_progresses_past_the_slow_limit_is_too_slow(tmp_path):
    tick = 4 * _run_cpu_seconds(tmp_path, b"x = 0\n") + 0.01
    with F.Harness(str(tmp_path), step_budget=10**12, timeout=tick, slow_limit=10 * tick, time_limit=None) as h:
        outcome = h.run("fuzz.mci", b"x = 0\nwhile true { x = x + 1 }\n")
    assert outcome.key is not None and outcome.key.startswith("too slow in run: mciscript.interpreter."), outcome.key
    assert F.category(outcome.key) == "too slow"


def test_the_progress_watch_tells_stuck_from_slow():
    progress = iter([None, (5, 0.0), (5, 0.0), (6, 0.0), (6, 0.5), (7, 0.5)])
    watch = F._ProgressWatch(lambda: next(progress), slow_limit=100.0)
    assert watch.tick(1.0)[0] == "hang"  # no interpreter yet after a whole tick: the set-up is stuck
    assert watch.tick(2.0) is None and watch.slow  # steps were counted
    assert watch.tick(3.0)[0] == "hang"  # neither steps nor simulated time since the last tick
    assert watch.tick(4.0) is None and watch.tick(5.0) is None  # a step; simulated time
    assert watch.tick(100.0)[0] == "too slow"


def test_ctrl_c_stops_a_campaign_with_its_summary(tmp_path, monkeypatch):
    # mci catches Ctrl-C itself (exit 130, the arm stopped): the campaign counted that as a failing
    # input and went on, with SIGINT ignored from then on.
    import os
    import signal

    from mciscript.interpreter import Interpreter

    real_run, runs = Interpreter.run, []

    def ctrl_c_in_the_third_run(self, *args):
        runs.append(1)
        if len(runs) == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return real_run(self, *args)

    monkeypatch.setattr(Interpreter, "run", ctrl_c_in_the_third_run)
    with F.Harness(str(tmp_path / "work")) as h:
        summary = F.fuzz(10, SEED, kinds=("grammar",), harness=h, out=str(tmp_path / "out"))
    assert len(runs) == 3 and summary.total < 10 and not summary.failures
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_processes_sharing_a_campaign_try_the_same_inputs_as_one(tmp_path, harness):
    one = F.fuzz(14, SEED, harness=harness)
    shared = F.fuzz_in_processes(2, 14, SEED, out=str(tmp_path), memory_mb=None)
    assert shared.tried == one.tried == {"grammar": 5, "mutation": 5, "bytes": 4}
    assert shared.exits == one.exits and not shared.failures
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "job-1" / "summary.json").is_file()


def test_a_python_warning_is_a_failure(harness, monkeypatch):
    import warnings

    from mciscript import values

    real = values.format_number

    def noisy(x):
        warnings.warn("overflow encountered in dot", RuntimeWarning)
        return real(x)

    monkeypatch.setattr(values, "format_number", noisy)
    outcome = harness.run("fuzz.mci", b"print 1.5\n")
    assert outcome.key is not None and outcome.key.startswith("warning from run: RuntimeWarning: overflow")


def test_huge_offsets_give_no_numpy_warning(harness):
    program = b"servoON\nsetControlPointOffset frame(1e200, 0, 0, 0, 0, 0)\ntry movePTPCartesianAbs pose(300, 0, 300, 180, 0, 0)\n"
    outcome = harness.run("fuzz.mci", program)  # found by fuzzing: numpy's norm overflowed
    assert outcome.key is None, outcome.detail


def test_an_unlocated_error_is_a_failure(harness, monkeypatch):
    from mciscript import errors

    monkeypatch.setattr(errors.MciError, "format", lambda self: f"error: {self.message}")
    outcome = harness.run("fuzz.mci", b"print 1 / 0\n")
    assert outcome.results[0].code == 0  # check: no error to locate
    assert outcome.key is not None and outcome.key.startswith("unlocated error from run")


def test_memory_limit_turns_a_runaway_string_into_memory_error(harness):
    with F.memory_limit(300):
        outcome = harness.run("fuzz.mci", b's = "ab"\nrepeat 40 { s = s + s }\n')
    assert outcome.key is None or outcome.key.startswith("MemoryError")
