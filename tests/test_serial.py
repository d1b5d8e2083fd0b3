"""The serial backend end to end on a simulated DYNAMIXEL bus (dxlsim://): start-up and
shut-down safety (asserted on the bytes the servos received), faults, scan, and agreement
with the kinematic backend."""

from __future__ import annotations

import io
import itertools

import pytest

from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as dxl
from mciscript.backends.dynamixel import servo_bus
from mciscript.cli import main

_names = itertools.count()


@pytest.fixture
def bus():
    """A simulated CRANE-X7 bus under a fresh name; yields (bus, url)."""
    name = f"test_arm_{next(_names)}"
    servos = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())  # the serial backend runs on wall time
    servo_bus.register_bus(name, servos)
    yield servos, f"dxlsim://{name}"
    servo_bus.unregister_bus(name)


def replace_servo(bus, servo_id: int, model: str, **registers):
    """A servo of another model or in another state, at the arm's baud rate."""
    bus.remove(servo_id)
    return bus.add(servo_bus.SimulatedServo(servo_id, model, **{"Baud Rate": ct.baud_code(3_000_000), **registers}))


def run(tmp_path, url: str, program: str, *options: str):
    path = tmp_path / "p.mci"
    path.write_text(program)
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "serial", "--robot", "crane_x7", "--port", url, *options, str(path)], out, err)
    return code, out.getvalue(), err.getvalue()


def writes_to(bus, name: str) -> list[tuple[int, dict]]:
    """(index in the log, {id: value}) of every WRITE or SYNC_WRITE of a control-table field."""
    field = ct.field(name)
    found = []
    for n, packet in enumerate(bus.instructions):
        if packet.instruction == dxl.WRITE and dxl.unpack_u16(packet.params, 0) == field.address:
            found.append((n, {packet.id: ct.decode(name, packet.params[2:2 + field.size])}))
        elif packet.instruction == dxl.SYNC_WRITE:
            address, size, data = dxl.parse_sync_write(packet)
            if address == field.address:
                found.append((n, {i: ct.decode(name, d) for i, d in data.items()}))
    return found


MOVE = """
servoON
setSpeedJoint 40
movePTPJointAbs [20, -30, 10, -90, 15, -45, 30]
closeGripper
sync
getFeedbackPosJoint -> q
print q
"""


def test_a_program_runs_end_to_end_and_agrees_with_the_kinematic_backend(tmp_path, bus):
    servos, url = bus
    code, out, err = run(tmp_path, url, MOVE)
    assert code == 0, err
    measured = [float(v) for v in out.strip()[1:-1].split(",")]
    for got, want in zip(measured, [20, -30, 10, -90, 15, -45, 30]):
        assert abs(got - want) <= 0.1  # the profile's tracking tolerance (one count is 0.088 degree)
    assert servos[9]["Goal Position"] == 1991  # the gripper was told to close


def test_start_up_pings_every_servo_then_holds_the_present_position_before_torque_on(tmp_path, bus):
    servos, url = bus
    replace_servo(servos, 4, "XM430-W350", position=2500)  # J3 is not at its zero when the program starts
    code, _, err = run(tmp_path, url, "servoON\nwait 0.05\n")
    assert code == 0, err
    log = servos.instructions
    pinged = [p.id for p in log if p.instruction == dxl.PING]
    assert pinged[:8] == [2, 3, 4, 5, 6, 7, 8, 9]
    first_write = next(n for n, p in enumerate(log) if p.instruction in (dxl.WRITE, dxl.SYNC_WRITE))
    assert first_write > max(n for n, p in enumerate(log[:first_write + 1]) if p.instruction == dxl.PING)
    torque_on = next(n for n, v in writes_to(servos, "Torque Enable") if any(v.values()))
    goals = [(n, v) for n, v in writes_to(servos, "Goal Position") if n < torque_on]
    assert goals and goals[-1][1][4] == 2500  # the goal was the present position
    watchdog = [(i, v) for _, d in writes_to(servos, "Bus Watchdog") for i, v in d.items()]
    for servo_id in range(2, 10):  # cleared (0), then 1 s in 20 ms units
        assert [v for i, v in watchdog if i == servo_id] == [0, 50]
    assert servos[9]["Operating Mode"] == 5  # the gripper in current-based position mode


def test_a_watchdog_tripped_by_the_last_run_is_cleared_at_start_up(tmp_path, bus):
    servos, url = bus
    replace_servo(servos, 4, "XM430-W350", position=2048, **{"Torque Enable": 1})
    servos[4]["Bus Watchdog"] = -1  # the last run ended holding the arm; the host went quiet
    code, out, err = run(tmp_path, url, "servoON\nmovePTPJointRel [0, 0, 10, 0, 0, 0, 0]\nsync\n"
                                        "getFeedbackPosJoint -> q\nprint q[2]\n")
    assert code == 0, err
    assert abs(float(out) - 10.0) <= 0.1  # J3 moved: its goals took


def test_a_missing_servo_is_a_clear_error_naming_it_and_nothing_is_written(tmp_path, bus):
    servos, url = bus
    servos.remove(5)
    code, _, err = run(tmp_path, url, "servoON\n")
    assert code == 4
    assert "servo 5 (J4) does not answer at 3000000 baud" in err
    assert not [p for p in servos.instructions if p.instruction in (dxl.WRITE, dxl.SYNC_WRITE)]


def test_a_wrong_servo_model_is_a_clear_error(tmp_path, bus):
    servos, url = bus
    replace_servo(servos, 3, "XM430-W350")
    code, _, err = run(tmp_path, url, "servoON\n")
    assert code == 4 and "servo 3 (J2) is a XM430-W350 (model 1020); the crane_x7 profile expects a XM540-W270" in err


# Waits for the first alarm (the control loop reads the servos every cycle), however long it takes.
UNTIL_AN_ALARM = "getActiveAlarm -> a\nwhile len(a) == 0 {\n    wait 0.01\n    getActiveAlarm -> a\n}\n"


def test_a_hardware_error_raises_an_alarm_naming_the_cause(tmp_path, bus):
    servos, url = bus
    program = ("servoON\ntry movePTPJointRel [30, 0, 0, 0, 0, 0, 0]\n" + UNTIL_AN_ALARM +
               "try sync\nprint rc.name\nprint a[0].description\ntry movePTPJointRel [1, 0, 0, 0, 0, 0, 0]\nprint rc.name\n")
    servos[6].inject_hardware_error(1 << 5)  # overload on J5's servo
    code, out, err = run(tmp_path, url, program)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "STATUS_ERR"
    assert "servo 6 (J5) reports a hardware error" in lines[1] and "overload" in lines[1].lower()
    assert lines[2] == "STATUS_ERR"  # no motion until clearAlarms


def test_a_servo_that_stops_answering_raises_an_alarm_and_the_arm_stops(tmp_path, bus, monkeypatch):
    servos, url = bus
    original = servos.receive
    start = servos[2].position
    ten_degrees = 10 * 4096 / 360  # in counts

    def receive(data):
        # Ten degrees into J1's move of forty (however long that took on this machine), J6's servo
        # loses its power.
        if abs(servos[2].position - start) > ten_degrees:
            servos[7].silent = True
        return original(data)

    monkeypatch.setattr(servos, "receive", receive)
    program = ("servoON\nmovePTPJointRel [40, 0, 0, 0, 0, 0, 0]\ntry sync\nprint rc.name\n"
               "getActiveAlarm -> a\nprint a[0].description\n"
               "getFeedbackPosJoint -> q1\nwait 0.3\ngetFeedbackPosJoint -> q2\nprint q1 == q2, q1[0] < 39\n")
    code, out, err = run(tmp_path, url, program)
    assert code == 0, err
    assert out.splitlines() == ["STATUS_ERR", "servo 7 (J6) does not answer (after 2 retries)", "true true"]


def test_crc_errors_are_retried_and_the_program_completes(tmp_path, bus, monkeypatch):
    """One answer in seven has a wrong CRC (never the retry of one: at random, three in a row
    would rightly be an alarm, and whether that happens would depend on how many cycles ran)."""
    servos, url = bus
    original = servos.receive
    corrupted = []

    def receive(data):
        answer = original(data)
        if answer and len(corrupted) < 1000 and (len(servos.instructions) % 7 == 0):
            corrupted.append(True)
            answer = answer[:-1] + bytes([answer[-1] ^ 0xFF])
        return answer

    monkeypatch.setattr(servos, "receive", receive)
    code, out, err = run(tmp_path, url, MOVE)
    assert len(corrupted) > 10  # and each was asked again
    assert code == 0, err


def test_a_lost_port_ends_the_run_with_exit_4(tmp_path, bus, monkeypatch):
    servos, url = bus
    from mciscript.backends.dynamixel import protocol_dxlsim

    calls = {"n": 0}
    original = protocol_dxlsim.Serial.write

    def pulled_after_a_while(self, data):
        calls["n"] += 1
        if calls["n"] > 60:
            raise protocol_dxlsim.SerialException("device disconnected")
        return original(self, data)

    monkeypatch.setattr(protocol_dxlsim.Serial, "write", pulled_after_a_while)
    code, _, err = run(tmp_path, url, "servoON\nmovePTPJointRel [30, 0, 0, 0, 0, 0, 0]\nsync\n")
    assert code == 4
    assert "the serial line was lost: device disconnected" in err
    assert "Traceback" not in err


def test_servo_off_is_torque_off_and_the_end_of_a_program_holds(tmp_path, bus):
    servos, url = bus
    code, _, err = run(tmp_path, url, "servoON\nwait 0.05\n")
    assert code == 0, err
    assert servos[2]["Torque Enable"] == 1  # on_exit = hold: a gravity-loaded arm must not fall
    servos.clear_log()
    code, _, err = run(tmp_path, url, "servoON\nwait 0.05\nservoOFF\n")
    assert code == 0, err
    torque = writes_to(servos, "Torque Enable")
    assert torque[-1][1] == {i: 0 for i in range(2, 10)}  # the last word to the servos: torque off
    assert all(servos[i]["Torque Enable"] == 0 for i in range(2, 10))


def test_scan_lists_every_servo(bus):
    servos, url = bus
    out, err = io.StringIO(), io.StringIO()
    assert main(["scan", "--port", url, "--baud", "3000000"], out, err) == 0, err.getvalue()
    lines = out.getvalue().splitlines()
    assert lines[-1] == "8 servos found"
    assert "id   3  XM540-W270 (model 1120)" in out.getvalue()


def test_the_serial_backend_needs_a_port_that_opens(tmp_path):
    code, _, err = run(tmp_path, "/dev/no-such-tty", "servoON\n")
    assert code == 4 and "the serial port /dev/no-such-tty would not open" in err


def silent_from(monkeypatch, bus, servo_id: int, instruction: int):
    """The servo stops answering when the first packet with this instruction reaches the bus."""
    original = bus.receive

    def receive(data):
        if any(packet.instruction == instruction for packet in dxl_packets(data)):
            bus[servo_id].silent = True
        return original(data)

    monkeypatch.setattr(bus, "receive", receive)


def dxl_packets(data: bytes):
    reader = dxl.PacketReader()
    reader.feed(data)
    return reader.packets()


# READ: Torque Enable in the configuration; WRITE: the Bus Watchdog; SYNC_READ: where the arm is.
@pytest.mark.parametrize("instruction", [dxl.READ, dxl.WRITE, dxl.SYNC_READ], ids=["READ", "WRITE", "SYNC_READ"])
def test_a_servo_that_stops_answering_during_start_up_is_a_clear_error(tmp_path, bus, monkeypatch, instruction):
    servos, url = bus
    silent_from(monkeypatch, servos, 7, instruction)
    code, out, err = run(tmp_path, url, 'servoON\nprint "moved"\n')
    assert code == 4, err
    assert "servo 7 (J6) does not answer at start-up (after 2 retries)" in err
    assert "internal error" not in err and out == ""
    assert servos.ports_closed == 1


def test_a_start_up_setting_the_servo_refuses_is_a_clear_error(tmp_path, bus, monkeypatch):
    servos, url = bus
    servos[9]["Current Limit"] = 10  # the profile's 200 mA grip is 74 units
    code, out, err = run(tmp_path, url, 'servoON\nprint "moved"\n')
    assert code == 4, err
    assert "servo 9 (the gripper) refuses Goal Current = 74 (data limit error) at start-up" in err
    assert out == "" and servos.ports_closed == 1


def test_a_joint_that_reads_outside_its_range_at_start_up_stops_before_anything_moves(tmp_path, bus):
    servos, url = bus
    replace_servo(servos, 5, "XM430-W350", position=3500)  # J4 (-159..0) would be at +127.6 degrees
    code, out, err = run(tmp_path, url, 'servoON\nprint "moved"\n')
    assert code == 4, err
    assert "J4 reads 127.6 degrees, outside its range -159..0: check zero and direction" in err
    assert out == ""
    assert not writes_to(servos, "Torque Enable") and not writes_to(servos, "Goal Position")


def test_a_position_reply_without_data_at_start_up_is_a_clear_error(tmp_path, bus, monkeypatch):
    servos, url = bus
    original = servos.receive

    def receive(data):
        replies = original(data)
        if any(packet.instruction == dxl.SYNC_READ for packet in dxl_packets(data)):
            answers = [dxl.status(packet.id) if packet.id == 7 else packet for packet in dxl_packets(replies)]
            replies = b"".join(packet.encode() for packet in answers)
        return replies

    monkeypatch.setattr(servos, "receive", receive)
    code, out, err = run(tmp_path, url, 'servoON\nprint "moved"\n')
    assert code == 4, err
    assert "servo 7 (J6) sent 0 bytes of data where 10 were asked for at start-up" in err
    assert out == ""
