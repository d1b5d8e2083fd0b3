"""What a run can leave behind: a CSV record, a plot, a snapshot and a movie (`mci run` options).

A Recorder watches the controller's control cycles: every `decimation`
cycles (10 by default), and once more at the end, it writes one CSV row (time, commanded and measured
joints, the control point's pose, the gripper, the state bits) and keeps the
row for the plot. Rows are flushed as they are written, so the file is
complete when a program aborts or is interrupted (on the wall clock the rows
arrive while the program waits: docs/controller.md, "Observers"). Motions are labelled with
the source line of the command that queued them.
"""

from __future__ import annotations

import contextlib
import csv
from dataclasses import dataclass, field
from typing import TextIO

from mciscript.commands import COMMANDS
from mciscript.mcitypes import OK

DECIMATION = 10  # control cycles per recorded row
MOVIE_FRAME_PERIOD = 0.1  # s of simulated time between frames of --movie
MAX_MOVIE_FRAMES = 1200  # then every other frame goes, and the period doubles (see Movie)
MOTION_COMMANDS = frozenset(name for name, command in COMMANDS.items() if command.is_motion)  # queued ones


@dataclass
class Row:
    time: float
    commanded: tuple[float, ...]
    measured: tuple[float, ...]
    pose: tuple[float, float, float, float, float, float]
    gripper: float
    state: int


class RecordWriteError(Exception):
    """The record's file could not be written on (a full disk): the run stops there. Raised once;
    the recorder then keeps its rows in memory only (for the plot)."""

    reported = False  # said to the user already (else the end of the run says it)


def drain_past_a_record_failure(clock) -> RecordWriteError | None:
    """clock.drain, once more after the record's first failure: the arm still comes to rest.
    The failure it let pass, if one."""
    try:
        clock.drain()
    except RecordWriteError as e:
        clock.drain()
        return e
    return None


@dataclass
class Recorder:
    controller: object
    csv_file: TextIO | None = None
    decimation: int = DECIMATION
    rows: list[Row] = field(default_factory=list)
    motion_lines: list[tuple[float, int, str]] = field(default_factory=list)  # (start time, line, command)
    _pending: list[tuple[int, str]] = field(default_factory=list)
    _cycle: int = 0
    failure: RecordWriteError | None = None  # the file's, once it could not be written on
    _writer: object = None

    def __post_init__(self):
        if self.csv_file is not None:
            self._writer = csv.writer(self.csv_file)
            axes = self.controller.profile.axis_count
            self._writer.writerow(
                ["time_s"]
                + [f"cmd_j{i}_deg" for i in range(1, axes + 1)]
                + [f"meas_j{i}_deg" for i in range(1, axes + 1)]
                + ["x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg", "gripper_pct", "state"]
            )
        self.controller.cycle_hooks.append(self.on_cycle)
        self.controller.motion_hooks.append(self.on_motion_start)

    def on_call(self, name: str, line: int, result) -> None:
        """The interpreter's report of a call: an accepted motion gets its source line."""
        if name in MOTION_COMMANDS and result.id == OK:
            self._pending.append((line, name))

    def on_motion_start(self, controller) -> None:
        if self._pending:
            line, name = self._pending.pop(0)
            self.motion_lines.append((controller.now, line, name))

    def on_cycle(self, controller) -> None:
        self._cycle += 1
        if self._cycle % self.decimation:
            return
        self.write_row(controller)

    def finish(self) -> None:
        """The last row: the state at the end (at rest, after a stop), whatever the decimation."""
        self.controller.deliver_cycles()
        if not self.rows or self.rows[-1].time < self.controller.now:
            self.write_row(self.controller)

    def write_row(self, controller) -> None:
        pose = controller.control_point_pose()
        row = Row(controller.now, tuple(controller.setpoint), tuple(controller.joints), pose,
                  controller.gripper_opening, controller.getState()[1])
        self.rows.append(row)
        if self._writer is not None:
            try:
                self._writer.writerow(
                    [_cell(row.time, 4)] + [_cell(v) for v in (*row.commanded, *row.measured, *row.pose, row.gripper)] + [row.state]
                )
                self.csv_file.flush()
            except OSError as e:  # a full disk: the rows so far stay in the file, and in memory for the plot
                self._writer = None
                with contextlib.suppress(OSError):
                    self.csv_file.close()
                self.failure = RecordWriteError(f"cannot write the record {self.csv_file.name}: {e.strerror or e} "
                                                "(the file ends here)")
                raise self.failure from None

    def forget_pending(self) -> None:
        """Calls accepted but discarded (stop, alarm) never start."""
        self._pending.clear()


def _cell(value: float, decimals: int = 5) -> str:
    return f"{value:.{decimals}f}"


# ---- the plot -------------------------------------------------------------------------------


def write_plot(recorder: Recorder, path: str, title: str) -> None:
    """Joint positions and velocities over time, the control point's path in x-y and x-z,
    with the start of each motion marked by its source line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = recorder.rows
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5))
    (ax_q, ax_xy), (ax_v, ax_xz) = axes
    if rows:
        t = [r.time for r in rows]
        joints = list(zip(*(r.measured for r in rows)))
        for n, q in enumerate(joints, start=1):
            ax_q.plot(t, q, label=f"J{n}")
            velocity = [0.0] + [(b - a) / (t2 - t1) for a, b, t1, t2 in zip(q, q[1:], t, t[1:])]
            ax_v.plot(t, velocity, label=f"J{n}")
        xs, ys, zs = ([r.pose[i] for r in rows] for i in range(3))
        ax_xy.plot(xs, ys, color="tab:blue")
        ax_xz.plot(xs, zs, color="tab:blue")
        for start, line, name in recorder.motion_lines:
            for ax in (ax_q, ax_v):
                ax.axvline(start, color="0.75", linewidth=0.8)
                ax.annotate(f"L{line}", (start, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                            rotation=90, va="top", ha="right", color="0.35")
            row = min(rows, key=lambda r: abs(r.time - start))
            ax_xy.annotate(f"L{line}", row.pose[:2], fontsize=7, color="0.35")
            ax_xz.annotate(f"L{line}", (row.pose[0], row.pose[2]), fontsize=7, color="0.35")
        ax_q.legend(fontsize=7, ncol=2)
    ax_q.set(title="joint positions", xlabel="time [s]", ylabel="degree")
    ax_v.set(title="joint velocities", xlabel="time [s]", ylabel="degree/s")
    ax_xy.set(title="control point, top view (x-y)", xlabel="x [mm]", ylabel="y [mm]")
    ax_xz.set(title="control point, side view (x-z)", xlabel="x [mm]", ylabel="z [mm]")
    for ax in (ax_xy, ax_xz):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, linewidth=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---- pictures -------------------------------------------------------------------------------


def write_snapshot(backend, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image

    matplotlib.image.imsave(path, backend.render())


class Movie:
    """Frames of the simulation every MOVIE_FRAME_PERIOD of simulated time, written as a GIF.

    While the program runs, each frame is only where everything is (the backend's state); the
    pictures are rendered at the end, all with one camera that frames the arm and the scene's
    objects over the whole run, so that they fill the picture and it does not jump. When a long
    run has MAX_MOVIE_FRAMES frames every other one is dropped and the period doubles, so the
    movie of a long program still plays in real time, at a lower frame rate."""

    def __init__(self, controller, backend, width: int = 320, height: int = 240):
        self.backend, self.width, self.height = backend, width, height
        self.frames = []  # backend states
        self.period = MOVIE_FRAME_PERIOD
        self._next = 0.0
        controller.cycle_hooks.append(self.on_cycle)

    def on_cycle(self, controller) -> None:
        if controller.now + 1e-9 >= self._next:
            self.frames.append(self.backend.state())
            self._next += self.period
            if len(self.frames) >= MAX_MOVIE_FRAMES:  # the next frame is due at an even multiple: _next stays
                del self.frames[1::2]
                self.period *= 2

    def write(self, path: str) -> None:
        from PIL import Image

        backend = self.backend
        end = backend.state()
        states = self.frames or [end]
        try:
            low, high = [], []
            for state in states:
                backend.restore(state)
                bounds = backend.bounds()
                low.append(bounds[0])
                high.append(bounds[1])
            bounds = (tuple(map(min, zip(*low))), tuple(map(max, zip(*high))))
            pictures = []
            for state in states:
                backend.restore(state)
                pictures.append(Image.fromarray(backend.render(self.width, self.height, bounds)).quantize(256))
        finally:
            backend.restore(end)
        first, rest = pictures[0], pictures[1:]
        first.save(path, format="GIF", save_all=True, append_images=rest, duration=round(self.period * 1000), loop=0)


__all__ = ["Recorder", "write_plot", "write_snapshot", "Movie"]
