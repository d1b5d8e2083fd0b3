"""The command table (mciscript/commands.py) against the MCI IDL, and the views derived from it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mciscript.commands import (
    BOTH_REVISIONS,
    COMMANDS,
    JARA_ONLY,
    REVISIONS,
    GROUPS,
    MCI_TYPES,
    format_help,
    format_listing,
    format_signature,
    lookup,
    markdown_reference,
)
from mciscript.mcitypes import RETURN_CODES

ROOT = Path(__file__).resolve().parent.parent

# The independent check: the operations as the IDL declares them, written out here
# (NEDO Middle IDL rev. 20100318 in IDL order, then the Common IDL; mci-spec.md §2.2, §2.3).
IDL_MIDDLE = """
closeGripper()
getBaseOffset(out HgMatrix offset)
getFeedbackPosCartesian(out CarPosWithElbow pos)
getMaxSpeedCartesian(out CartesianSpeed speed)
getMaxSpeedJoint(out DoubleSeq speed)
getMinAccelTimeCartesian(out double aclTime)
getMinAccelTimeJoint(out double aclTime)
getSoftLimitCartesian(out LimitValue xLimit, out LimitValue yLimit, out LimitValue zLimit)
moveGripper(in ULONG angleRatio)
moveLinearCartesianAbs(in CarPosWithElbow carPoint)
moveLinearCartesianRel(in CarPosWithElbow carPoint)
movePTPCartesianAbs(in CarPosWithElbow carPoint)
movePTPCartesianRel(in CarPosWithElbow carPoint)
movePTPJointAbs(in JointPos jointPoints)
movePTPJointRel(in JointPos jointPoints)
openGripper()
pause()
resume()
stop()
setAccelTimeCartesian(in double aclTime)
setAccelTimeJoint(in double aclTime)
setBaseOffset(in HgMatrix offset)
setControlPointOffset(in HgMatrix offset)
setMaxSpeedCartesian(in CartesianSpeed speed)
setMaxSpeedJoint(in DoubleSeq speed)
setMinAccelTimeCartesian(in double aclTime)
setMinAccelTimeJoint(in double aclTime)
setSoftLimitCartesian(in LimitValue xLimit, in LimitValue yLimit, in LimitValue zLimit)
setSpeedCartesian(in ULONG spdRatio)
setSpeedJoint(in ULONG spdRatio)
"""

# The JARA Middle IDL (rev. 20140205, mci-spec.md §2.4) is the 30 above, then these five.
IDL_JARA_MIDDLE = """
moveCircularCartesianAbs(in CarPosWithElbow carPointR, in CarPosWithElbow carPointT)
moveCircularCartesianRel(in CarPosWithElbow carPointR, in CarPosWithElbow carPointT)
setHome(in JointPos jointPoint)
getHome(out JointPos jointPoint)
goHome()
"""

IDL_COMMON = """
clearAlarms()
getActiveAlarm(out AlarmSeq alarms)
getFeedbackPosJoint(out JointPos pos)
getManipInfo(out ManipInfo manipInfo)
getSoftLimitJoint(out LimitSeq softLimit)
getState(out ULONG state)
servoOFF()
servoON()
setSoftLimitJoint(in LimitSeq softLimit)
"""


def _parse_idl(text: str) -> dict[str, list[tuple[str, str, str]]]:
    """name -> [(direction, type, parameter name), ...] in IDL order."""
    ops: dict[str, list[tuple[str, str, str]]] = {}
    for line in text.strip().splitlines():
        m = re.fullmatch(r"(\w+)\((.*)\)", line.strip())
        assert m, line
        params = [tuple(p.split()) for p in m.group(2).split(",") if p.strip()]
        ops[m.group(1)] = params  # type: ignore[assignment]
    return ops


MIDDLE = _parse_idl(IDL_MIDDLE)
JARA_MIDDLE = _parse_idl(IDL_JARA_MIDDLE)
COMMON = _parse_idl(IDL_COMMON)

MOTION = {
    "moveLinearCartesianAbs",
    "moveLinearCartesianRel",
    "movePTPCartesianAbs",
    "movePTPCartesianRel",
    "movePTPJointAbs",
    "movePTPJointRel",
    "moveCircularCartesianAbs",
    "moveCircularCartesianRel",
    "goHome",
}
GRIPPER = {"openGripper", "closeGripper", "moveGripper"}

REGENERATE = (
    "docs/commands.md is out of date; regenerate it from the table with\n"
    "  PYTHONPATH=. python -c \"from mciscript.commands import markdown_reference; "
    "open('docs/commands.md', 'w', encoding='utf-8').write(markdown_reference())\""
)


def test_exactly_44_commands_35_middle_9_common():
    assert len(MIDDLE) == 30 and len(JARA_MIDDLE) == 5 and len(COMMON) == 9
    assert len(COMMANDS) == 44
    levels = [cmd.level for cmd in COMMANDS.values()]
    assert levels.count("Middle") == 35
    assert levels.count("Common") == 9


def test_names_and_order_equal_the_idl():
    assert list(COMMANDS) == list(MIDDLE) + list(JARA_MIDDLE) + list(COMMON)
    assert [n for n, c in COMMANDS.items() if c.level == "Middle"] == list(MIDDLE) + list(JARA_MIDDLE)
    assert [n for n, c in COMMANDS.items() if c.level == "Common"] == list(COMMON)
    for name, cmd in COMMANDS.items():
        assert cmd.name == name


def test_revisions():
    """The NEDO revision's 39 are in both; the five the JARA IDL adds are JARA only."""
    assert set(REVISIONS) == {BOTH_REVISIONS, JARA_ONLY}
    assert {n for n, c in COMMANDS.items() if c.revision == BOTH_REVISIONS} == set(MIDDLE) | set(COMMON)
    assert {n for n, c in COMMANDS.items() if c.revision == JARA_ONLY} == set(JARA_MIDDLE)


def _listing_block(listing: str, name: str) -> str:
    """One command's lines in `mci commands`: its signature line and the lines indented under it."""
    lines = listing.splitlines()
    start = next(i for i, line in enumerate(lines) if re.match(rf"  {name}\b", line))
    block = [lines[start]]
    for line in lines[start + 1:]:
        if not line.startswith("    "):
            break
        block.append(line)
    return "\n".join(block)


def test_listings_show_the_revision():
    listing = format_listing()
    for name, cmd in COMMANDS.items():
        block = _listing_block(listing, name)
        assert ("JARA 20140205 only" in block) == (cmd.revision == JARA_ONLY), name
        assert f"MCI revision: {REVISIONS[cmd.revision]}." in format_help(cmd)
    reference = markdown_reference()
    for name in JARA_MIDDLE:
        assert f"### {name}\n\n`{format_signature(COMMANDS[name])}`\n\nMiddle level. MCI revision: JARA 20140205 only." in reference


@pytest.mark.parametrize("name", list(MIDDLE) + list(JARA_MIDDLE) + list(COMMON))
def test_parameters_equal_the_idl(name):
    cmd = COMMANDS[name]
    expected = (MIDDLE | JARA_MIDDLE | COMMON)[name]
    actual = [("in", p.type, p.name) for p in cmd.inputs] + [("out", p.type, p.name) for p in cmd.outputs]
    assert actual == expected


def test_every_param_type_is_an_mci_type():
    for cmd in COMMANDS.values():
        for p in cmd.inputs + cmd.outputs:
            assert p.type in MCI_TYPES, (cmd.name, p.name, p.type)
            assert p.description, (cmd.name, p.name)


@pytest.mark.parametrize(
    "name, param, unit",
    [
        ("movePTPJointAbs", "jointPoints", "degree"),
        ("movePTPJointRel", "jointPoints", "degree"),
        ("movePTPCartesianAbs", "carPoint", "mm, degree"),
        ("moveLinearCartesianRel", "carPoint", "mm, degree"),
        ("getFeedbackPosCartesian", "pos", "mm, degree"),
        ("getFeedbackPosJoint", "pos", "degree"),
        ("setMaxSpeedJoint", "speed", "degree/s"),
        ("getMaxSpeedCartesian", "speed", "mm/s, degree/s"),
        ("setAccelTimeJoint", "aclTime", "s"),
        ("getMinAccelTimeCartesian", "aclTime", "s"),
        ("setSpeedCartesian", "spdRatio", "%"),
        ("moveGripper", "angleRatio", "%"),
        ("setSoftLimitCartesian", "zLimit", "mm"),
        ("setSoftLimitJoint", "softLimit", "degree"),
        ("getState", "state", ""),
        ("moveCircularCartesianAbs", "carPointR", "mm, degree"),
        ("moveCircularCartesianRel", "carPointT", "mm, degree"),
        ("setHome", "jointPoint", "degree"),
        ("getHome", "jointPoint", "degree"),
    ],
)
def test_nedo_units(name, param, unit):
    cmd = COMMANDS[name]
    (p,) = [p for p in cmd.inputs + cmd.outputs if p.name == param]
    assert p.unit == unit


def test_returns_start_with_ok_and_are_known_codes():
    for cmd in COMMANDS.values():
        assert cmd.returns and cmd.returns[0] == "OK", cmd.name
        assert len(set(cmd.returns)) == len(cmd.returns), cmd.name
        for code in cmd.returns:
            assert code in RETURN_CODES, (cmd.name, code)


def test_motion_and_gripper_commands():
    assert {n for n, c in COMMANDS.items() if c.group == "motion"} == MOTION
    assert {n for n, c in COMMANDS.items() if c.group == "gripper"} == GRIPPER
    assert {n for n, c in COMMANDS.items() if c.is_motion} == MOTION | GRIPPER
    for name in MOTION | GRIPPER:
        returns = COMMANDS[name].returns
        for code in ("NOT_SV_ON_ERR", "STATUS_ERR", "VALUE_ERR", "FULL_MOTION_QUEUE_ERR", "NG"):
            assert code in returns, (name, code)


def test_controller_specific_codes():
    assert "STATUS_ERR" in COMMANDS["setControlPointOffset"].returns
    assert "NG" in COMMANDS["resume"].returns
    for name, cmd in COMMANDS.items():
        if name.startswith("set"):
            assert "VALUE_ERR" in cmd.returns, name
        if not cmd.is_motion:
            assert "NOT_SV_ON_ERR" not in cmd.returns, name
            assert "FULL_MOTION_QUEUE_ERR" not in cmd.returns, name


def test_groups():
    assert set(GROUPS) == {"motion", "gripper", "control", "servo", "alarm", "feedback", "setting"}
    for cmd in COMMANDS.values():
        assert cmd.group in GROUPS, cmd.name
        assert cmd.level in ("Middle", "Common")
        assert cmd.summary and "\n" not in cmd.summary, cmd.name
        assert cmd.description, cmd.name
    assert {n for n, c in COMMANDS.items() if c.group == "control"} == {"pause", "resume", "stop"}
    assert {n for n, c in COMMANDS.items() if c.group == "servo"} == {"servoON", "servoOFF"}
    assert {n for n, c in COMMANDS.items() if c.group == "alarm"} == {"clearAlarms", "getActiveAlarm"}
    assert {n for n, c in COMMANDS.items() if c.group == "feedback"} == {
        "getFeedbackPosJoint",
        "getFeedbackPosCartesian",
        "getState",
        "getManipInfo",
    }


def test_lookup():
    assert lookup("movePTPJointAbs") is COMMANDS["movePTPJointAbs"]
    assert lookup("moveptpjointabs") is None
    assert lookup("gohome") is None
    assert lookup("moveCircular") is None


def test_format_signature():
    assert format_signature(COMMANDS["movePTPJointAbs"]) == "movePTPJointAbs jointPoints: JointPos [degree]"
    assert format_signature(COMMANDS["getSoftLimitCartesian"]) == (
        "getSoftLimitCartesian -> xLimit: LimitValue [mm], yLimit: LimitValue [mm], zLimit: LimitValue [mm]"
    )
    assert format_signature(COMMANDS["getState"]) == "getState -> state: ULONG"
    assert format_signature(COMMANDS["servoON"]) == "servoON"


def test_format_help():
    text = format_help(COMMANDS["movePTPJointAbs"])
    assert "degree" in text
    assert "VALUE_ERR" in text
    assert "-3" in text
    assert "jointPoints" in text
    for cmd in COMMANDS.values():
        text = format_help(cmd)
        assert text.startswith(cmd.name)
        for code in cmd.returns:
            assert code in text and str(RETURN_CODES[code]) in text
        assert max(len(line) for line in text.splitlines()) <= 78, cmd.name


def test_format_listing():
    text = format_listing()
    for name in COMMANDS:
        assert re.search(rf"^  {name}\b", text, re.MULTILINE), name
    assert max(len(line) for line in text.splitlines()) <= 100


def test_docs_equal_markdown_reference():
    path = ROOT / "docs" / "commands.md"
    assert path.exists(), REGENERATE
    assert path.read_text(encoding="utf-8") == markdown_reference(), REGENERATE


def test_markdown_reference_shape():
    text = markdown_reference()
    assert text.startswith("# Command reference\n")
    assert "mciscript/commands.py" in text
    for name in COMMANDS:
        assert f"\n### {name}\n" in text
