"""Paths: where the joints are at each value of the path parameter s in [0, 1].

A JointPath is a straight line in joint space (PTP moves). A SampledPath holds
the joint solutions of IK at points of a Cartesian straight line or arc (linear
and circular moves), evenly spaced or at the path parameters it is given, and
interpolates the joints linearly between them.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass


@dataclass(frozen=True)
class JointPath:
    start: tuple[float, ...]
    end: tuple[float, ...]

    def joints_at(self, s: float) -> tuple[float, ...]:
        if s >= 1.0:
            return self.end
        return tuple(a + (b - a) * s for a, b in zip(self.start, self.end))


@dataclass(frozen=True)
class SampledPath:
    samples: tuple[tuple[float, ...], ...]  # joints at s = i / (len - 1), or at positions[i]
    positions: tuple[float, ...] | None = None  # s of each sample, from 0 to 1; None: evenly spaced

    @property
    def start(self) -> tuple[float, ...]:
        return self.samples[0]

    @property
    def end(self) -> tuple[float, ...]:
        return self.samples[-1]

    def joints_at(self, s: float) -> tuple[float, ...]:
        last = len(self.samples) - 1
        if s >= 1.0:
            return self.samples[-1]
        if s <= 0.0:
            return self.samples[0]
        if self.positions is not None:
            i = bisect_right(self.positions, s) - 1
            a, b = self.positions[i], self.positions[i + 1]
            return _between(self.samples[i], self.samples[i + 1], (s - a) / (b - a))
        x = s * last
        i = int(x)
        return _between(self.samples[i], self.samples[i + 1], x - i)


def _between(a: tuple[float, ...], b: tuple[float, ...], f: float) -> tuple[float, ...]:
    return tuple(p + (q - p) * f for p, q in zip(a, b))
