"""A minimal MCI servant of either revision, from plain omniidl stubs: it logs every call.

Run as `python minimal_servant.py STUBS REVISION IOR_DIR LOG`. It writes
Common.ior and Middle.ior to IOR_DIR, then serves: each call appends one JSON
line [operation, arguments] to LOG and returns OK, except getBaseOffset, which
raises CORBA::NO_IMPLEMENT as generated stubs left unfinished do.
"""

import json
import math
import os
import sys

stubs, revision, ior_dir, log_path = sys.argv[1:5]
sys.path.insert(0, stubs)

from omniORB import CORBA  # noqa: E402

if revision == "nedo":
    import _GlobalIDL as interfaces  # noqa: E402
    import _GlobalIDL__POA as skeletons  # noqa: E402
    import RTC as types  # noqa: E402
else:
    import JARA_ARM as interfaces  # noqa: E402,F401
    import JARA_ARM__POA as skeletons  # noqa: E402
    types = interfaces

log = open(log_path, "a", buffering=1)


def plain(value):
    """A CORBA value as JSON."""
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "__dict__"):
        return {k: plain(v) for k, v in vars(value).items() if not k.startswith("_")}
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


def ok():
    return types.RETURN_ID(0, "")


JOINTS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
POSE = [[1.0, 0.0, 0.0, 0.25], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.5]]
if revision == "nedo":
    JOINTS = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    POSE = [[1.0, 0.0, 0.0, 250.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 500.0]]

# What the getters answer (after the RETURN_ID).
REPLIES = {
    "getFeedbackPosJoint": lambda: (JOINTS,),
    "getState": lambda: (0x01,),
    "getFeedbackPosCartesian": lambda: (types.CarPosWithElbow(POSE, 0.0, 0),),
    "getManipInfo": lambda: (types.ManipInfo("test", "minimal", 6, 10, False),),
    "getMaxSpeedJoint": lambda: ([1.0] * 6,),
    "getActiveAlarm": lambda: ([],),
}


def operation(name, outs):
    def call(self, *args):
        log.write(json.dumps([name, plain(list(args))]) + "\n")
        if name == "getBaseOffset":
            raise CORBA.NO_IMPLEMENT(0, CORBA.COMPLETED_NO)
        if outs == 0:
            return ok()
        return (ok(), *REPLIES[name]())

    return call


def servant(skeleton):
    methods = {name: operation(name, len(d[1]) - 1) for name, d in skeleton._omni_op_d.items()}
    return type("Logged" + skeleton.__name__, (skeleton,), methods)()


orb = CORBA.ORB_init(["minimal_servant", "-ORBendPoint", "giop:tcp:127.0.0.1:0"], CORBA.ORB_ID)
poa = orb.resolve_initial_references("RootPOA")
objects = {}
for name in ("Common", "Middle"):
    one = servant(getattr(skeletons, f"ManipulatorCommonInterface_{name}"))
    poa.activate_object(one)
    objects[name] = (one, poa.servant_to_reference(one))
poa._get_the_POAManager().activate()
for name, (_, ref) in objects.items():
    scratch = os.path.join(ior_dir, f".{name}.tmp")
    with open(scratch, "w") as f:
        f.write(orb.object_to_string(ref) + "\n")
    os.replace(scratch, os.path.join(ior_dir, f"{name}.ior"))
orb.run()
