"""The MCI over CORBA: `mci serve`, `mci run --remote`, in separate processes over loopback.

The clients and the minimal servant in tests/corba/ use only stubs that plain
`omniidl -bpython` generates from the project's IDL, so what they check is what
any MCI client or servant of either revision sees. Every wait for a server has
a safety net of minutes: a verdict never depends on the machine's speed.
"""

from __future__ import annotations

import filecmp
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from mciscript.corba import stubgen

HERE = Path(__file__).resolve().parent
CLIENT = HERE / "corba" / "stub_client.py"
SERVANT = HERE / "corba" / "minimal_servant.py"
SAFETY_NET = 240.0  # s: only a real hang takes this long
IOR_FILES = ("Common.ior", "Middle.ior", "JARA_Common.ior", "JARA_Middle.ior")


# ---- fixtures ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stubs(tmp_path_factory) -> Path:
    """Stubs of both revisions made by plain omniidl from the project's IDL files (no package option)."""
    out = tmp_path_factory.mktemp("stubs")
    for revision, files in stubgen.REVISIONS.items():
        (out / revision).mkdir()
        subprocess.run([stubgen.tool("omniidl"), "-bpython", "-C", str(out / revision), *files],
                       cwd=stubgen.IDL / revision, check=True, env=_tool_env())
    return out


def _tool_env() -> dict:
    return dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")


def _wait_for(condition, what: str, process: subprocess.Popen | None = None) -> None:
    end = time.monotonic() + SAFETY_NET
    while not condition():
        if process is not None and process.poll() is not None:
            raise AssertionError(f"{what}: the process ended with {process.returncode}: "
                                 f"{process.stderr.read() if process.stderr else ''}")
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {SAFETY_NET:g} s")
        time.sleep(0.05)


@contextmanager
def mci_serve(tmp_path: Path, *options: str, robot: str = "panda"):
    """A running `mci serve` on the kinematic backend, its IOR files in tmp_path/iors."""
    iors = tmp_path / "iors"
    process = subprocess.Popen([sys.executable, "-m", "mciscript", "serve", "--backend", "kinematic", "--robot", robot,
                                "--ior-dir", str(iors), *options],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: all((iors / name).exists() for name in IOR_FILES), "the IOR files", process)
        yield process, iors
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(SAFETY_NET)
            except subprocess.TimeoutExpired:
                process.kill()
                raise


@contextmanager
def minimal_servant(tmp_path: Path, stubs: Path, revision: str):
    """The logging servant of tests/corba/minimal_servant.py; yields (IOR folder, log path, process)."""
    iors, log = tmp_path / f"servant-{revision}", tmp_path / f"calls-{revision}.jsonl"
    iors.mkdir()
    process = subprocess.Popen([sys.executable, str(SERVANT), str(stubs / revision), revision, str(iors), str(log)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: (iors / "Middle.ior").exists() and (iors / "Common.ior").exists(), "the servant's IORs", process)
        yield iors, log, process
    finally:
        process.kill()
        process.wait()


def client(stubs: Path, revision: str, scenario: str, target: str) -> dict:
    done = subprocess.run([sys.executable, str(CLIENT), str(stubs / revision), revision, scenario, target],
                          capture_output=True, text=True, timeout=SAFETY_NET)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def mci(*args: str, timeout: float = SAFETY_NET) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mciscript", *args], capture_output=True, text=True, timeout=timeout)


def calls(log: Path) -> list:
    return [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ---- the stubs --------------------------------------------------------------------------------------------


def test_the_committed_stubs_are_what_omniidl_makes_of_the_idl(tmp_path):
    stubgen.generate(tmp_path)
    for revision in stubgen.REVISIONS:
        made, committed = tmp_path / revision, stubgen.STUBS / revision
        files = sorted(p.relative_to(made) for p in made.rglob("*.py"))
        assert files == sorted(p.relative_to(committed) for p in committed.rglob("*.py"))
        different = [str(f) for f in files if not filecmp.cmp(made / f, committed / f, shallow=False)]
        assert different == [], f"regenerate with `python -m mciscript.corba.stubgen`: {different}"


# ---- mci serve, driven by clients that know only the IDL --------------------------------------------------------------


def _check_refusals(result: dict, comment_parts: dict[str, str]) -> None:
    for name, part in comment_parts.items():
        code, comment = result[name]
        assert code == -3, f"{name}: {result[name]}"
        assert part in comment, f"{name}: {comment!r} does not name {part!r}"
    # An unsigned long cannot be negative or past 2**32: the client's own ORB refuses to send it.
    assert result["negative_ulong"] == "BAD_PARAM"
    assert result["huge_ulong"] == "BAD_PARAM"


REFUSALS = {"nan_joint": "nan", "short_joint": "7", "speed_150": "150", "speed_0": "0",
            "inverted_limits": "limit", "inf_accel": "inf"}


def test_a_client_of_the_nedo_revision_drives_the_arm_in_mm_and_degrees(tmp_path, stubs):
    with mci_serve(tmp_path) as (server, iors):
        result = client(stubs, "nedo", "drive", str(iors))
    assert result["imported_mciscript"] is False
    assert result["servoON"][0] == 0 and result["move"][0] == 0
    assert result["q0"] == [0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0]  # the Panda's ready pose, in degrees
    assert result["q1"] == pytest.approx(result["target"], abs=1e-6)
    assert 400.0 < result["pose"]["carPos"][2][3] < 600.0  # mm
    assert result["info"][:3] == ["Franka Emika", "Panda", 7]
    _check_refusals(result, REFUSALS)
    assert result["linear_up"][0] == 0
    assert result["z_after"] == pytest.approx(result["pose"]["carPos"][2][3] + 100.0, abs=1e-3)
    assert result["alarms"] == 0


def test_a_client_of_the_jara_revision_drives_the_same_arm_in_si_units(tmp_path, stubs):
    with mci_serve(tmp_path) as (server, iors):
        nedo = client(stubs, "nedo", "drive", str(iors))
        jara = client(stubs, "jara", "drive", str(iors))
    assert jara["imported_mciscript"] is False
    assert jara["move"][0] == 0
    assert jara["q1"] == pytest.approx(jara["target"], abs=1e-8)
    assert jara["target"][0] - jara["q0"][0] == pytest.approx(math.radians(10.0))
    assert jara["z_after"] == pytest.approx(jara["pose"]["carPos"][2][3] + 0.1, abs=1e-6)  # m
    assert jara["maxSpeedCartesian"] == pytest.approx([nedo["maxSpeedCartesian"][0] / 1000.0,
                                                       math.radians(nedo["maxSpeedCartesian"][1])])
    flat = [v for pair in nedo["softLimitJoint"] for v in pair]
    assert [v for pair in jara["softLimitJoint"] for v in pair] == pytest.approx([math.radians(v) for v in flat])
    _check_refusals(jara, REFUSALS)
    # The JARA revision's own operations.
    assert jara["setHome"][0] == 0
    assert jara["getHome"][0][0] == 0 and jara["getHome"][1] == pytest.approx(jara["q0"])
    assert jara["circular"][0] == 0
    assert jara["after_circle"] == pytest.approx(jara["circle_target"], abs=1e-6)
    assert jara["collinear_circle"][0] == -3
    assert jara["goHome"][0] == 0
    assert jara["q_after_goHome"] == pytest.approx(jara["q0"], abs=1e-8)


def test_calls_from_several_clients_at_once_each_get_an_mci_answer(tmp_path, stubs):
    with mci_serve(tmp_path) as (server, iors):
        clients = [subprocess.Popen([sys.executable, str(CLIENT), str(stubs / rev), rev, "hammer", str(iors)],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                   for rev in ("nedo", "jara", "nedo")]
        results = []
        for c in clients:
            stdout, stderr = c.communicate(timeout=SAFETY_NET)
            assert c.returncode == 0, stderr
            results.append(json.loads(stdout))
        after = client(stubs, "nedo", "drive", str(iors))  # and the server still serves
        assert server.poll() is None
    for r in results:
        assert r["problems"] == []
        assert r["calls"] == 4 * 25 * 4 + 4 * 5
        assert set(r["codes"]) <= {0, -2, -5}  # OK; STATUS_ERR and FULL_MOTION_QUEUE_ERR are honest answers too
    assert after["move"][0] == 0


def test_sigterm_brakes_removes_the_ior_files_and_exits_143(tmp_path, stubs):
    with mci_serve(tmp_path) as (server, iors):
        moved = mci("run", "--remote", str(iors), _program(tmp_path, "servoON\nmovePTPJointRel [150, 0, 0, 0, 0, 0, 0]\n"))
        assert moved.returncode == 0, moved.stderr
        server.send_signal(signal.SIGTERM)
        server.wait(SAFETY_NET)
    assert server.returncode == 143
    assert "terminated: the arm was stopped" in server.stderr.read()
    assert list(iors.iterdir()) == []


def test_sigint_exits_130(tmp_path):
    with mci_serve(tmp_path) as (server, iors):
        server.send_signal(signal.SIGINT)
        server.wait(SAFETY_NET)
    assert server.returncode == 130
    assert list(iors.iterdir()) == []


def test_the_objects_are_bound_in_a_naming_service(tmp_path, stubs):
    port = free_port()
    names = subprocess.Popen([stubgen.tool("omniNames"), "-start", str(port), "-always", "-datadir", str(tmp_path),
                              "-ORBendPoint", f"giop:tcp:127.0.0.1:{port}"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_tool_env())
    try:
        _wait_for(lambda: _listening(port), "omniNames", names)
        naming = f"corbaloc::127.0.0.1:{port}/NameService"
        url = f"corbaname::127.0.0.1:{port}#mciscript"
        with mci_serve(tmp_path, "--naming", naming) as (server, iors):
            result = client(stubs, "jara", "drive", url)
            assert result["move"][0] == 0
            run = mci("run", "--remote", url, _program(tmp_path, "getManipInfo -> m\nprint m.type\n"))
            assert (run.returncode, run.stdout) == (0, "Panda\n"), run.stderr
            # Naming the JARA Middle object itself: its Common is the one beside it, and SI units are spoken.
            jara = mci("run", "--remote", f"{url}/JARA_Middle",
                       _program(tmp_path, "servoON\ngetFeedbackPosJoint -> q\nprint q[1]\nmovePTPJointRel [0, 10, 0, 0, 0, 0, 0]\n"
                                          "sync\ngetFeedbackPosJoint -> q\nprint q[1]\n"))
            assert jara.returncode == 0, jara.stderr
            before, after = map(float, jara.stdout.split())
            assert after - before == pytest.approx(10.0)
        gone = mci("run", "--remote", url, _program(tmp_path, "servoON\n"))
        assert gone.returncode == 4
        assert url in gone.stderr
    finally:
        names.kill()
        names.wait()


# ---- mci run --remote ---------------------------------------------------------------------------------------


def _program(tmp_path: Path, text: str, name: str = "p.mci") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_mci_run_remote_runs_a_program_on_mci_serve(tmp_path):
    program = _program(tmp_path, """servoON
getFeedbackPosJoint -> q
print q
movePTPJointRel [10, 0, 0, 0, 0, 0, 0]
sync
getFeedbackPosJoint -> q
print q
try setSpeedJoint 150
print rc
try moveGripper -5
print rc
""")
    with mci_serve(tmp_path) as (server, iors):
        run = mci("run", "--remote", str(iors), program)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines() == [
        "[0, -45, 0, -135, 0, 90, 45]",
        "[10, -45, 0, -135, 0, 90, 45]",
        'VALUE_ERR "speed ratio 150 is outside 1..100"',
        "VALUE_ERR \"angleRatio -5 cannot be sent: the IDL's unsigned long takes 0 to 4294967295\"",
    ]


def test_each_statement_is_one_call_on_a_nedo_servant(tmp_path, stubs):
    program = _program(tmp_path, """servoON
movePTPJointAbs [1, 2, 3, 4, 5, 6]
getFeedbackPosJoint -> q
print q
setSpeedJoint 30
try getBaseOffset -> m
print rc
moveLinearCartesianAbs pose(250, 0, 500, 0, 0, 0)
""")
    with minimal_servant(tmp_path, stubs, "nedo") as (iors, log, servant):
        run = mci("run", "--remote", str(iors), program)
        seen = calls(log)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines() == ["[10, 20, 30, 40, 50, 60]",
                                       'NOT_IMPLEMENTED "the server does not implement getBaseOffset (CORBA::NO_IMPLEMENT)"']
    assert [name for name, _ in seen] == ["servoON", "movePTPJointAbs", "getFeedbackPosJoint", "setSpeedJoint",
                                          "getBaseOffset", "moveLinearCartesianAbs"]
    assert seen[1][1] == [[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]]
    assert seen[3][1] == [30]
    pose = seen[5][1][0]
    assert pose["carPos"] == [[1.0, 0.0, 0.0, 250.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 500.0]]
    assert pose["elbow"] == "nan" and pose["structFlag"] == 0  # a free elbow travels as NaN


def test_a_jara_servant_is_spoken_to_in_si_units(tmp_path, stubs):
    program = _program(tmp_path, """movePTPJointAbs [90, 0, -45, 0, 0, 180]
getFeedbackPosJoint -> q
print q
moveLinearCartesianAbs pose(250, 0, 500, 0, 0, 0, elbow = 30)
getFeedbackPosCartesian -> p
print p
moveCircularCartesianRel pose(0, 50, 0, 0, 0, 0), pose(0, 100, 0, 0, 0, 90)
setHome [0, 0, 0, 0, 0, 90]
""")
    with minimal_servant(tmp_path, stubs, "jara") as (iors, log, servant):
        run = mci("run", "--remote", str(iors), program)
        seen = calls(log)
    assert run.returncode == 0, run.stderr
    assert [name for name, _ in seen] == ["movePTPJointAbs", "getFeedbackPosJoint", "moveLinearCartesianAbs",
                                          "getFeedbackPosCartesian", "moveCircularCartesianRel", "setHome"]
    via, target = seen[4][1]
    assert [row[3] for row in via["carPos"]] == pytest.approx([0.0, 0.05, 0.0])
    assert [row[3] for row in target["carPos"]] == pytest.approx([0.0, 0.1, 0.0])
    assert target["carPos"][0][:2] == pytest.approx([0.0, -1.0])  # a quarter turn about z: the rotation is unscaled
    assert seen[5][1][0] == pytest.approx([0, 0, 0, 0, 0, math.pi / 2])
    assert seen[0][1][0] == pytest.approx([math.pi / 2, 0.0, -math.pi / 4, 0.0, 0.0, math.pi])
    pose = seen[2][1][0]
    assert [row[3] for row in pose["carPos"]] == pytest.approx([0.25, 0.0, 0.5])
    assert pose["elbow"] == pytest.approx(math.radians(30))
    printed = [float(v) for v in run.stdout.splitlines()[0].strip("[]").split(",")]
    assert printed == pytest.approx([math.degrees(v) for v in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)], abs=1e-3)
    assert run.stdout.splitlines()[1] == "pose(250, 0, 500, 0, 0, 0, elbow=0, flag=0)"


def test_a_program_on_the_folder_of_mci_serve_speaks_jara_and_goes_home(tmp_path):
    program = _program(tmp_path, "servoON\nsetHome [10, -45, 0, -135, 0, 90, 45]\ngoHome\nsync\n"
                                 "getHome -> h\nprint h\ngetFeedbackPosJoint -> q\nprint round(q[0])\n")
    with mci_serve(tmp_path) as (server, iors):
        run = mci("run", "--remote", str(iors), program)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines() == ["[10, -45, 0, -135, 0, 90, 45]", "10"]


def test_a_jara_command_on_a_nedo_server_is_not_implemented_and_not_sent(tmp_path, stubs):
    program = _program(tmp_path, "try goHome\nprint rc\ntry getHome -> h\nprint rc.id\nservoON\n")
    with minimal_servant(tmp_path, stubs, "nedo") as (iors, log, servant):
        run = mci("run", "--remote", str(iors), program)
        seen = calls(log)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines() == [
        'NOT_IMPLEMENTED "the server speaks the NEDO revision of the MCI, which has no goHome"', "-6"]
    assert [name for name, _ in seen] == ["servoON"]


def test_a_server_that_goes_away_is_exit_4_naming_it(tmp_path, stubs):
    program = _program(tmp_path, "servoON\nrepeat 100000 {\n    getState -> s\n    wait 0.05\n}\n")
    with minimal_servant(tmp_path, stubs, "nedo") as (iors, log, servant):
        run = subprocess.Popen([sys.executable, "-m", "mciscript", "run", "--remote", str(iors), program],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for(lambda: any(name == "getState" for name, _ in calls(log)), "the first getState", run)
        servant.kill()
        servant.wait()
        stdout, stderr = run.communicate(timeout=SAFETY_NET)
    assert run.returncode == 4
    assert f"the MCI server at {iors} went away" in stderr
    again = mci("run", "--remote", str(iors), program)
    assert again.returncode == 4
    assert f"cannot reach the MCI server at {iors}" in again.stderr


def test_remote_refuses_the_options_of_a_local_arm(tmp_path):
    program = _program(tmp_path, "servoON\n")
    for options in (["--record", str(tmp_path / "r.csv")], ["--robot", "crane_x7"], ["--backend", "kinematic"]):
        run = mci("run", "--remote", str(tmp_path), *options, program)
        assert run.returncode == 2, options
        assert "--remote" in run.stderr


def test_a_folder_without_iors_is_exit_4(tmp_path):
    run = mci("run", "--remote", str(tmp_path), _program(tmp_path, "servoON\n"))
    assert run.returncode == 4
    assert "Common.ior" in run.stderr


def test_serve_refuses_a_bad_listen_address(tmp_path):
    run = mci("serve", "--backend", "kinematic", "--listen", "localhost:99999")
    assert run.returncode == 2
    assert "--listen" in run.stderr


def test_serve_on_a_port_already_taken_is_exit_2_with_the_reason(tmp_path):
    with mci_serve(tmp_path, "--listen", f"127.0.0.1:{(port := free_port())}"):
        run = mci("serve", "--backend", "kinematic", "--ior-dir", str(tmp_path / "second"), "--listen", f"127.0.0.1:{port}")
    assert run.returncode == 2, run.stderr
    assert f"mci: cannot listen on 127.0.0.1:{port} (CORBA::INITIALIZE); is the port in use" in run.stderr
    assert "internal error" not in run.stderr


def test_the_repl_drives_a_remote_arm(tmp_path):
    with mci_serve(tmp_path) as (server, iors):
        repl = subprocess.run([sys.executable, "-m", "mciscript", "repl", "--remote", str(iors)],
                              input="servoON\nmovePTPJointRel [5, 0, 0, 0, 0, 0, 0]\nsync\ngetFeedbackPosJoint -> q\nq[0]\n",
                              capture_output=True, text=True, timeout=SAFETY_NET)
    assert repl.returncode == 0, repl.stderr
    assert repl.stdout.splitlines() == ["5"]


def test_a_server_whose_arm_is_unplugged_ends_with_exit_4(tmp_path):
    from mciscript.backends.dynamixel import servo_bus
    from tests.test_control_loop import slow_profile

    servos = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    iors = tmp_path / "iors"
    with servo_bus.PtyServoBus(servos, poll=0.005) as served:
        server = subprocess.Popen([sys.executable, "-m", "mciscript", "serve", "--backend", "serial", "--robot",
                                   slow_profile(tmp_path), "--port", served.path, "--ior-dir", str(iors)],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _wait_for(lambda: all((iors / name).exists() for name in IOR_FILES), "the IOR files", server)
        except BaseException:
            server.kill()
            raise
    # The bus is gone: the control loop loses the serial line, and the server ends.
    try:
        server.wait(SAFETY_NET)
    finally:
        if server.poll() is None:
            server.kill()
    assert server.returncode == 4
    assert "error:" in server.stderr.read()
    assert list(iors.iterdir()) == []


def test_serve_says_when_the_naming_service_cannot_be_reached(tmp_path):
    run = mci("serve", "--backend", "kinematic", "--naming", f"corbaloc::127.0.0.1:{free_port()}/NameService",
              "--ior-dir", str(tmp_path / "iors"))
    assert run.returncode == 2
    assert "cannot bind the names in the naming service" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "iors").exists() or list((tmp_path / "iors").iterdir()) == []
