"""The servants of `mci serve`: the MCI's CORBA operations on the one controller.

One servant class per interface and revision is built from the command table:
each operation converts its in arguments to the language's values (the JARA
revision's SI units to mm and degrees), calls the controller's method of the
same name, and converts the out values back. Calls from any number of
clients, on the ORB's threads, are serialised by one lock (the `Arm`), so the
controller sees one call at a time, in the order they were taken. No call can
stop the server: an exception in a call becomes NG with a comment.
"""

from __future__ import annotations

import sys
import threading
import traceback
from typing import Callable, TextIO

from mciscript.commands import COMMANDS, Command
from mciscript.corba.convert import Revision
from mciscript.mcitypes import NG, STATUS_ERR, VALUE_ERR, ReturnId


class Arm:
    """The controller behind a lock: what every servant calls."""

    def __init__(self, controller, log: TextIO = sys.stderr) -> None:
        self.controller = controller
        self.lock = threading.Lock()
        self.log = log
        self.closing = False  # set when the server shuts down: calls then get STATUS_ERR
        self.backend_failure: str | None = None  # the backend's error, once it has failed

    def call(self, name: str, values: list):
        """The controller's method `name` with `values`: a ReturnId, or a tuple of it and the outs."""
        from mciscript.backends import BackendError

        with self.lock:
            if self.closing:
                return ReturnId(STATUS_ERR, "the server is shutting down")
            try:
                return getattr(self.controller, name)(*values)
            except BackendError as e:
                self.backend_failure = self.backend_failure or str(e)
                return ReturnId(NG, f"the backend failed: {e}")
            except Exception as e:  # a bug of ours: the client gets NG, the server goes on
                self.log.write(f"internal error in {name}: {type(e).__name__}: {e}\n")
                traceback.print_exc(file=self.log)
                return ReturnId(NG, f"internal error in the server: {type(e).__name__}: {e}")


# Out values sent when a command fails and has nothing to report (the IDL needs a value).
def _placeholder(revision: Revision, mci_type: str):
    t = revision.types
    zero_matrix = [[0.0] * 4 for _ in range(3)]
    return {
        "JointPos": [], "DoubleSeq": [], "LimitSeq": [], "AlarmSeq": [],
        "HgMatrix": zero_matrix,
        "CarPosWithElbow": t.CarPosWithElbow(zero_matrix, 0.0, 0),
        "LimitValue": t.LimitValue(0.0, 0.0),
        "CartesianSpeed": t.CartesianSpeed(0.0, 0.0),
        "ULONG": 0, "double": 0.0,
        "ManipInfo": t.ManipInfo("", "", 0, 0, False),
    }[mci_type]


def _operation(command: Command, revision: Revision, arm: Arm) -> Callable:
    """The servant's method for one command."""
    inputs, outputs = command.inputs, command.outputs

    def operation(self, *args):
        rid, outs = None, ()
        try:
            values = [revision.from_wire(a, p.type, p.unit) for a, p in zip(args, inputs)]
        except (TypeError, ValueError, OverflowError) as e:  # the ORB checked the types; this is a value it let through
            rid = ReturnId(VALUE_ERR, f"{command.name}: an argument cannot be read: {e}")
        if rid is None:
            result = arm.call(command.name, values)
            rid, outs = (result[0], result[1:]) if outputs else (result, ())
        wire = revision.result_out(rid)
        if not outputs:
            return wire
        if rid.ok and len(outs) == len(outputs) and all(v is not None for v in outs):
            outs = [revision.to_wire(v, p.type, p.unit) for v, p in zip(outs, outputs)]
        else:
            outs = [_placeholder(revision, p.type) for p in outputs]
        return (wire, *outs)

    operation.__name__ = command.name
    return operation


def _not_implemented(name: str) -> Callable:
    def operation(self, *args):
        from omniORB import CORBA

        raise CORBA.NO_IMPLEMENT(0, CORBA.COMPLETED_NO)

    operation.__name__ = name
    return operation


def servant(skeleton: type, revision: Revision, arm: Arm):
    """A servant of the interface whose POA skeleton class is `skeleton`: every operation of
    the IDL, each calling the controller's command of the same name."""
    methods = {}
    for name in skeleton._omni_op_d:
        command = COMMANDS.get(name)
        methods[name] = _operation(command, revision, arm) if command is not None else _not_implemented(name)
    cls = type(f"{revision.name}_{skeleton.__name__}", (skeleton,), methods)
    return cls()
