"""The PyBullet simulation backend (the default): the profile's URDF on a floor, with gravity.

PyBullet runs in DIRECT mode (headless; `--gui` opens its window), stepped on
simulated time. The physics steps at 100 Hz, a whole number of control
cycles (every 10th cycle of the Panda's 1 ms): each physics step drives every
arm joint by position control towards the controller's latest setpoint, with
the setpoints' velocity over the step as feed-forward and the URDF's effort
as the force limit, so the arm follows the setpoints interpolated in between; the gripper joints are driven
together to the same opening (PyBullet ignores `<mimic>`). Feedback is read
from the simulation, not echoed from the setpoints: after a physics step its
joint positions, in the cycles between two steps those positions carried on
at the measured joint velocities.

Contacts become alarms: a link of the arm touching the floor or a scene
object, except the gripper's fingers touching an object that is not fixed
(that is a grasp), checked after every physics step; and a link touching
another link of the arm more than two joints away, checked every
SELF_CHECK_PERIOD of simulated time (the planner's pre-flight keeps planned
paths clear of the arm itself; the physics does not collide the arm with
itself, which would cost twice the time of a step). Scene objects are boxes
on the floor, from the profile's `[[scene.boxes]]`, a `--scene` file or
NAME.scene.toml beside the program; a box is an object to pick, or with
`fixed = true` an obstacle that nothing may touch.
"""

from __future__ import annotations

import math
import os

from mciscript.backends.base import Backend, BackendError
from mciscript.backends.scene import Box, SceneError, parse_boxes, read_scene
from mciscript.mcitypes import Alarm, AlarmType
from mciscript.quiet import quiet

ALARM_COLLISION = 200
_RADIANS = math.pi / 180.0
_DEGREES = 180.0 / math.pi

# Friction of the fingers and of the boxes, so that a grasp holds.
_GRIP_FRICTION = 1.5
# The physics step aimed at, rounded to a whole number of control cycles (docs/simulator.md: the
# arm tracks the kinematic reference within 0.005 degrees at this rate, at 40 % of the cost of 250 Hz).
PHYSICS_PERIOD = 0.01  # s
# The share of a joint's position error its motor corrects in one physics step. PyBullet's default
# 0.1 suits 1 ms steps; at 10 ms it leaves the arm 0.002 degrees low under gravity at rest, 1 (the whole
# error at once; the velocity feed-forward does the rest) 0.0002.
_POSITION_GAIN = 1.0
# Joint speeds below this (degree/s) are rest: the feedback between physics steps is not carried on.
_STILL = 1e-3
# Simulated time between two checks of the arm against itself.
SELF_CHECK_PERIOD = 0.02  # s


def _import_pybullet():
    """pybullet, imported without the build-time line it prints on stderr (fd 2) at import."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    with quiet(2):
        import pybullet
    return pybullet


class SimBackend(Backend):
    name = "sim"
    physics_steps = True

    def __init__(self, profile, gui: bool = False, scene: tuple[Box, ...] = ()):
        super().__init__(profile)
        pybullet = _import_pybullet()
        import pybullet_data

        from mciscript.planner.kinematics import urdf_path

        self.p = pybullet
        self._gui = gui
        if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # PyBullet would end the whole process from its C code ("cannot connect to X server")
            raise BackendError("--gui needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set "
                               "(run headless without --gui, or under xvfb-run)")
        try:
            with quiet(1):  # the GUI prints its OpenGL set-up on stdout, into the program's output
                self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        except pybullet.error as e:
            raise BackendError(f"the simulator would not start: {e}") from None
        if self.client < 0:
            raise BackendError("the simulator would not start (no display for --gui?)")
        self._dt = profile.control_cycle
        self._cycles_per_step = max(1, round(PHYSICS_PERIOD / self._dt))
        self.physics_step = self._dt * self._cycles_per_step
        self._steps_per_self_check = max(1, round(SELF_CHECK_PERIOD / self.physics_step))
        self._call(pybullet.setAdditionalSearchPath, pybullet_data.getDataPath())
        self._call(pybullet.setGravity, 0, 0, -9.81)
        self._call(pybullet.setTimeStep, self.physics_step)
        self.floor = self._call(pybullet.loadURDF, "plane.urdf")
        try:  # no self-collision in the physics: it is checked every SELF_CHECK_PERIOD instead
            self.robot = self._call(pybullet.loadURDF, urdf_path(profile), useFixedBase=True)
        except pybullet.error as e:
            raise BackendError(f"the simulator could not load {urdf_path(profile)}: {e}") from None
        self._find_joints()
        self._boxes: dict[int, Box] = {}
        for box in (*parse_boxes(list(profile.scene_boxes), profile.source), *scene):
            self._add_box(box)
        for index, angle in zip(self.arm, profile.start):
            pybullet.resetJointState(self.robot, index, math.radians(angle), physicsClientId=self.client)
        self._gripper_ratio = 100.0 if self.gripper else 0.0
        for index in self.gripper:
            pybullet.resetJointState(self.robot, index, self._gripper_position(self._gripper_ratio), physicsClientId=self.client)
        self._setpoint = [math.radians(a) for a in profile.start]  # the target of the last physics step
        self._still = [0.0] * len(self.arm)
        self._gains = [_POSITION_GAIN] * len(self.arm)
        self._commanded = tuple(float(a) for a in profile.start)
        self._stepped = None  # the setpoint of the last physics step: none yet, so the first one sends it
        self._arm_moving = False
        self._gripper_changed = True
        self._cycle = 0  # control cycles since the last physics step
        self._physics_steps = 0
        self._contacts: set[tuple[int, int, int]] = set()
        self._self_contacts: set[tuple[int, int, int]] = set()
        self._new_alarms: list[Alarm] = []
        self._read()

    # ---- set-up ------------------------------------------------------------------------

    def _call(self, function, *args, **kwargs):
        return function(*args, physicsClientId=self.client, **kwargs)

    def _find_joints(self) -> None:
        p = self.p
        by_name, self.link_names, self._limits = {}, {-1: "base"}, {}
        parent, fixed = {}, {}
        for i in range(p.getNumJoints(self.robot, physicsClientId=self.client)):
            info = p.getJointInfo(self.robot, i, physicsClientId=self.client)
            by_name[info[1].decode()] = i
            self.link_names[i] = info[12].decode()
            self._limits[i] = (info[8], info[9], info[10])  # lower, upper, effort
            parent[i], fixed[i] = info[16], info[2] == p.JOINT_FIXED
        self._rigid_root = {i: self._root_of(i, parent, fixed) for i in self.link_names}
        self._parent = parent
        try:
            self.arm = [by_name[j.urdf_name] for j in self.profile.joints]
            self.gripper = [by_name[name] for name in self.profile.gripper.joints] if self.profile.gripper else []
        except KeyError as e:
            raise BackendError(f"{self.profile.source}: the URDF has no joint {e.args[0]}") from None
        self._forces = [max(self._limits[i][2], 1.0) for i in self.arm]
        self._read_joints = self.arm + self.gripper[:1]  # the fingers move together: the first one tells the opening
        self._grip_force = [max(self._limits[i][2], 1.0) for i in self.gripper]
        # The links before the first arm joint stand on the floor; the links from the flange on
        # (hand, fingers) may touch each other: they are one rigid hand.
        self._base_links = {i for i in self.link_names if i < self.arm[0]}
        first_hand_link = self.arm[-1] + 1
        self._hand_links = {i for i in self.link_names if i >= first_hand_link}
        self._finger_links = set(self.gripper)
        for i in self._finger_links:
            p.changeDynamics(self.robot, i, lateralFriction=_GRIP_FRICTION, physicsClientId=self.client)
        self._couple_fingers()
        self._self_pairs = self._pairs_that_can_touch()
        self._self_links = sorted({link for pair in self._self_pairs for link in pair})

    def _pairs_that_can_touch(self) -> list[tuple[int, int]]:
        """The pairs of links of the arm that a self-check looks at: not those that touch by design
        (parts of one rigid body, bodies at most two joints apart, the parts of the hand), and only
        links that have a collision shape."""
        links = [i for i in sorted(self.link_names)
                 if self.p.getCollisionShapeData(self.robot, i, physicsClientId=self.client)]
        pairs = []
        for n, a in enumerate(links):
            for b in links[n + 1:]:
                if not (self._neighbours(a, b) or (a in self._hand_links and b in self._hand_links)):
                    pairs.append((a, b))
        return pairs

    def _couple_fingers(self) -> None:
        """Keep the fingers symmetric, as the URDF's <mimic> means: a gear constraint between
        each further finger and the first (PyBullet ignores <mimic>). Without it the two
        position-controlled fingers saturate on an object and the object slides between them."""
        p = self.p
        for finger in self.gripper[1:]:
            first = self.gripper[0]
            gear = p.createConstraint(self.robot, first, self.robot, finger, jointType=p.JOINT_GEAR,
                                      jointAxis=[1, 0, 0], parentFramePosition=[0, 0, 0],
                                      childFramePosition=[0, 0, 0], physicsClientId=self.client)
            p.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=100, physicsClientId=self.client)

    @staticmethod
    def _root_of(link: int, parent: dict, fixed: dict) -> int:
        """The first link up the chain that moves: links joined by fixed joints are one rigid body."""
        while link >= 0 and fixed[link]:
            link = parent[link]
        return link

    def _neighbours(self, a: int, b: int) -> bool:
        """Links at most two moving joints apart (parts of one rigid body count as one) touch by
        design, as a wrist's links do (the pairs a MoveIt SRDF would list as never colliding)."""
        return b in self._near(a) or a in self._near(b)

    def _near(self, link: int) -> set[int]:
        """The rigid bodies one and two moving joints up the chain from link's body, and its own."""
        bodies, body = [], self._rigid_root[link]
        for _ in range(3):
            bodies.append(body)
            if body < 0:
                break
            body = self._rigid_root[self._parent[body]]
        return {i for i, root in self._rigid_root.items() if root in bodies}

    def _add_box(self, box: Box) -> None:
        p = self.p
        half = [s / 2000.0 for s in box.size]
        shape = self._call(p.createCollisionShape, p.GEOM_BOX, halfExtents=half)
        visual = self._call(p.createVisualShape, p.GEOM_BOX, halfExtents=half, rgbaColor=list(box.color))
        orientation = p.getQuaternionFromEuler((0, 0, math.radians(box.yaw)))
        body = self._call(p.createMultiBody, baseMass=0.0 if box.fixed else box.mass, baseCollisionShapeIndex=shape,
                          baseVisualShapeIndex=visual, basePosition=[v / 1000.0 for v in box.position],
                          baseOrientation=orientation)
        # A box at rest sleeps (no contact with the floor to solve each step) until something touches it.
        self._call(p.changeDynamics, body, -1, lateralFriction=_GRIP_FRICTION,
                   activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING)
        self._boxes[body] = box

    def _gripper_position(self, ratio: float) -> float:
        """A finger joint's position for an opening in %: 0 closed (lower limit), 100 open (upper)."""
        lower, upper, _ = self._limits[self.gripper[0]]
        return lower + (upper - lower) * ratio / 100.0

    # ---- the Backend interface --------------------------------------------------------------

    def command(self, joints: tuple[float, ...], gripper: float) -> None:
        self._commanded = joints
        if gripper != self._gripper_ratio:
            self._gripper_ratio = gripper
            self._gripper_changed = True

    def step(self, dt: float) -> None:
        self._cycle += 1
        if self._cycle < self._cycles_per_step:  # between physics steps: carry on at the measured speed
            if not self._moving:
                return
            elapsed = self._cycle * self._dt
            self._joints = tuple([q + v * elapsed for q, v in zip(self._measured, self._speeds)])
            self._opening = min(100.0, max(0.0, self._measured_opening + self._opening_speed * elapsed))
            return
        self._cycle = 0
        try:
            self._step_physics()
        except self.p.error as e:
            if not self.p.isConnected(physicsClientId=self.client):
                raise BackendError("the simulator window was closed") from None
            raise BackendError(f"the simulator failed: {e}") from None

    def _step_physics(self) -> None:
        p, client = self.p, self.client
        # The motors get where the arm should be now and the speed that takes it to the new setpoint by
        # the end of the step (a target at the step's end would put the arm a step ahead). PyBullet's
        # motors keep their targets: they are sent again only when the setpoint changes or the arm stops.
        if self._commanded is not self._stepped:
            target = [v * _RADIANS for v in self._commanded]
            rate = 1.0 / self.physics_step
            velocity = [(b - a) * rate for a, b in zip(self._setpoint, target)]
            p.setJointMotorControlArray(self.robot, self.arm, p.POSITION_CONTROL, targetPositions=self._setpoint,
                                        targetVelocities=velocity, forces=self._forces, positionGains=self._gains,
                                        physicsClientId=client)
            self._setpoint, self._stepped = target, self._commanded
            self._arm_moving = True
        elif self._arm_moving:  # the setpoint stands still: hold it
            p.setJointMotorControlArray(self.robot, self.arm, p.POSITION_CONTROL, targetPositions=self._setpoint,
                                        targetVelocities=self._still, forces=self._forces, positionGains=self._gains,
                                        physicsClientId=client)
            self._arm_moving = False
        if self._gripper_changed and self.gripper:
            position = self._gripper_position(self._gripper_ratio)
            p.setJointMotorControlArray(self.robot, self.gripper, p.POSITION_CONTROL,
                                        targetPositions=[position] * len(self.gripper),
                                        forces=self._grip_force, physicsClientId=client)
            self._gripper_changed = False
        p.stepSimulation(physicsClientId=client)
        self._physics_steps += 1
        self._read()
        self._watch_contacts()
        if self._physics_steps % self._steps_per_self_check == 0:
            self._watch_self_contacts()

    def _read(self) -> None:
        p = self.p
        states = p.getJointStates(self.robot, self._read_joints, physicsClientId=self.client)
        n = len(self.arm)
        self._measured = tuple([s[0] * _DEGREES for s in states[:n]])
        self._speeds = tuple([s[1] * _DEGREES for s in states[:n]])
        self._joints = self._measured
        self._moving = max(map(abs, self._speeds)) > _STILL or (self.gripper and abs(states[n][1]) > 1e-6)
        if self.gripper:
            lower, upper, _ = self._limits[self.gripper[0]]
            self._measured_opening = 100.0 * (states[n][0] - lower) / (upper - lower)
            self._opening_speed = 100.0 * states[n][1] / (upper - lower)
        else:
            self._measured_opening = self._opening_speed = 0.0
        self._opening = self._measured_opening

    def feedback(self) -> tuple[tuple[float, ...], float]:
        return self._joints, self._opening

    def _watch_contacts(self) -> None:
        """New contacts that are not allowed become alarms, once per pair of links."""
        now = set()
        for contact in self.p.getContactPoints(bodyA=self.robot, physicsClientId=self.client):
            other, link, other_link = contact[2], contact[3], contact[4]
            if self._allowed(other, link, other_link):
                continue
            pair = (other, link, other_link)
            now.add(pair)
            if pair not in self._contacts:
                self._new_alarms.append(Alarm(ALARM_COLLISION, AlarmType.FAULT, "collision: " + self._describe(*pair)))
        self._contacts = now

    def _watch_self_contacts(self) -> None:
        """Links of the arm that touch (or overlap: the physics lets them pass) become alarms, once
        per pair. Only pairs whose bounding boxes overlap are asked for their closest points."""
        p, robot, client = self.p, self.robot, self.client
        boxes = {link: p.getAABB(robot, link, physicsClientId=client) for link in self._self_links}
        now = set()
        for a, b in self._self_pairs:
            (a0, a1), (b0, b1) = boxes[a], boxes[b]
            if (a0[0] > b1[0] or b0[0] > a1[0] or a0[1] > b1[1] or b0[1] > a1[1] or a0[2] > b1[2] or b0[2] > a1[2]):
                continue
            if p.getClosestPoints(robot, robot, 0.0, a, b, physicsClientId=client):
                pair = (robot, a, b)
                now.add(pair)
                if pair not in self._self_contacts:
                    self._new_alarms.append(Alarm(ALARM_COLLISION, AlarmType.FAULT, "collision: " + self._describe(*pair)))
        self._self_contacts = now

    def _allowed(self, other: int, link: int, other_link: int) -> bool:
        if other == self.robot:  # the physics does not collide the arm with itself (see _watch_self_contacts)
            return True
        if other in self._boxes:
            return link in self._finger_links and not self._boxes[other].fixed  # a grasp
        return other == self.floor and link in self._base_links

    def _describe(self, other: int, link: int, other_link: int) -> str:
        ours = self.link_names.get(link, f"link {link}")
        if other == self.robot:
            return f"{ours} touches {self.link_names.get(other_link, f'link {other_link}')}"
        if other == self.floor:
            return f"{ours} touches the floor"
        return f"{ours} touches {self._boxes[other].name}"

    def poll_alarms(self) -> list[Alarm]:
        alarms, self._new_alarms = self._new_alarms, []
        return alarms

    def close(self) -> None:
        try:
            with quiet(1):
                self.p.disconnect(physicsClientId=self.client)
        except self.p.error:
            pass

    # ---- for tests, pictures and the examples --------------------------------------------

    def box_positions(self) -> dict[str, tuple[float, float, float]]:
        """Where each box's centre is now, in mm."""
        out = {}
        for body, box in self._boxes.items():
            position, _ = self.p.getBasePositionAndOrientation(body, physicsClientId=self.client)
            out[box.name] = tuple(1000.0 * v for v in position)
        return out

    def state(self):
        """Where everything is now (joints, boxes), for a picture rendered later (see restore)."""
        p, client = self.p, self.client
        joints = tuple(s[0] for s in p.getJointStates(self.robot, list(range(len(self.link_names) - 1)), physicsClientId=client))
        boxes = tuple(p.getBasePositionAndOrientation(body, physicsClientId=client) for body in self._boxes)
        return joints, boxes

    def restore(self, state) -> None:
        """Put everything where state says (for pictures only: the run is over)."""
        p, client = self.p, self.client
        joints, boxes = state
        for index, q in enumerate(joints):
            p.resetJointState(self.robot, index, q, physicsClientId=client)
        for body, (position, orientation) in zip(self._boxes, boxes):
            p.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=client)

    def bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The axis-aligned box (m) around the arm's links and the scene's objects now: what a
        picture frames (the floor reaches everywhere, so it does not count)."""
        p, client = self.p, self.client
        boxes = [p.getAABB(self.robot, link, physicsClientId=client) for link in self.link_names]
        boxes += [p.getAABB(body, physicsClientId=client) for body in self._boxes]
        low = tuple(min(b[0][i] for b in boxes) for i in range(3))
        high = tuple(max(b[1][i] for b in boxes) for i in range(3))
        return low, high

    def render(self, width: int = 640, height: int = 480, bounds=None):
        """An RGB picture of the scene (numpy array, height × width × 3), by the software renderer,
        framed so that `bounds` (default: the arm and the objects now) fill it."""
        import numpy as np

        p = self.p
        view, projection = _framing(p, bounds or self.bounds(), width / height)
        _, _, rgba, _, _ = p.getCameraImage(width, height, view, projection, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=self.client)
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]


# Where the camera looks from (azimuth from the arm's x axis, elevation above the floor) and its
# vertical field of view; the framed box fills this much of the picture's width or height.
_CAMERA_AZIMUTH, _CAMERA_ELEVATION, _CAMERA_FOV = 40.0, 25.0, 50.0  # degrees
_FILL = 0.92


def _framing(p, bounds, aspect: float):
    """View and projection matrices that put the box `bounds` (m) in the middle of the picture,
    as large as it fits: the box's corners are projected, and the camera moved and brought
    nearer until they span _FILL of the picture's width or height."""
    import numpy as np

    low, high = np.array(bounds[0]), np.array(bounds[1])
    corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
    azimuth, elevation = math.radians(_CAMERA_AZIMUTH), math.radians(_CAMERA_ELEVATION)
    forward = -np.array([math.cos(azimuth) * math.cos(elevation), math.sin(azimuth) * math.cos(elevation), math.sin(elevation)])
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = math.tan(math.radians(_CAMERA_FOV) / 2)
    tan_h = tan_v * aspect
    target = (low + high) / 2
    distance = max(0.3, float(np.linalg.norm(high - low)))
    for _ in range(8):
        relative = corners - (target - forward * distance)
        depth = np.maximum(relative @ forward, 1e-3)
        sx, sy = (relative @ right) / (depth * tan_h), (relative @ up) / (depth * tan_v)
        span = max((sx.max() - sx.min()) / 2, (sy.max() - sy.min()) / 2)
        # Re-centre on the middle of the projected corners, then move to make the span fill the picture.
        middle = float(np.median(depth))
        target = target + right * (sx.max() + sx.min()) / 2 * middle * tan_h + up * (sy.max() + sy.min()) / 2 * middle * tan_v
        distance = max(0.05, distance + middle * (span / _FILL - 1.0))
    view = p.computeViewMatrix(cameraEyePosition=(target - forward * distance).tolist(), cameraTargetPosition=target.tolist(),
                               cameraUpVector=up.tolist())
    projection = p.computeProjectionMatrixFOV(fov=_CAMERA_FOV, aspect=aspect, nearVal=0.02, farVal=20.0)
    return view, projection


__all__ = ["Box", "SceneError", "SimBackend", "read_scene", "parse_boxes", "ALARM_COLLISION"]
