"""The kinematic backend: ideal tracking, no physics.

The joints and the gripper are exactly where the controller commands them,
every cycle.
It is the reference the other backends are compared against.
"""

from __future__ import annotations

from mciscript.backends.base import Backend


class KinematicBackend(Backend):
    name = "kinematic"
    needs_every_cycle = False

    def __init__(self, profile):
        super().__init__(profile)
        self._joints = tuple(float(q) for q in profile.start)
        self._gripper = 100.0 if profile.gripper else 0.0  # the hand starts open

    def command(self, joints: tuple[float, ...], gripper: float) -> None:
        self._joints = joints
        self._gripper = gripper

    def step(self, dt: float) -> None:
        pass

    def feedback(self) -> tuple[tuple[float, ...], float]:
        return self._joints, self._gripper
