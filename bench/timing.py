"""Shared by the benchmarks: the median wall time of a call (the machines are noisy), and the
same measured side by side with baselines, so that a ratio compares times of the same moments."""

from __future__ import annotations

import statistics
import time


def median_time(repeats: int, fn) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


BASELINE_CALLS = 20  # a baseline's sample: the mean of this many calls in a row


def side_by_side(repeats: int, fn, baselines: dict) -> tuple[float, dict]:
    """fn's median wall time over repeats, and each baseline's (a callable: the mean of
    BASELINE_CALLS calls in a row), one sample of each taken right after each call of fn.
    fn may return the time of its own measured part (a float); else its whole call counts."""
    times, samples = [], {name: [] for name in baselines}
    for _ in range(repeats):
        t0 = time.perf_counter()
        measured = fn()
        times.append(measured if isinstance(measured, float) else time.perf_counter() - t0)
        for name, baseline in baselines.items():
            samples[name].append(baseline_sample(baseline))
    return statistics.median(times), {name: statistics.median(v) for name, v in samples.items()}


def baseline_sample(baseline) -> float:
    """One sample of a baseline: the mean wall time of BASELINE_CALLS calls in a row."""
    t0 = time.perf_counter()
    for _ in range(BASELINE_CALLS):
        baseline()
    return (time.perf_counter() - t0) / BASELINE_CALLS
