"""The controller layer: the MCI surface (44 commands), state, alarms, settings and time.

The interpreter talks to a `Controller` through the `MciController` protocol
and lets time pass through a clock (`SimulatedClock`, or on the wall clock `LoopClock`).
"""

from mciscript.controller.clock import Clock, LoopClock, SimulatedClock
from mciscript.controller.controller import Controller
from mciscript.controller.protocol import MciController, command_names

__all__ = ["Clock", "Controller", "MciController", "LoopClock", "SimulatedClock", "command_names"]
