"""The PyBullet simulation backend (the default): the profile's URDF on a floor, with gravity.

PyBullet runs in DIRECT mode (headless; `--gui` opens its window), stepped on
simulated time: one physics step of the profile's control cycle (1 ms for the
Panda) per control cycle, so the arm is commanded at the rate its controller
runs and no setpoint is skipped. Every arm joint is position-controlled to the
controller's setpoint, with the setpoint's velocity as feed-forward and the
URDF's effort as the force limit; the gripper joints are driven together to
the same opening (PyBullet ignores `<mimic>`). Feedback is read from the
simulation, not echoed from the setpoints.

Contacts become alarms: a link of the arm touching the floor, another link
of the arm or a scene object, except the gripper's fingers touching a scene
object (that is a grasp). Scene objects are boxes on the floor, from the
profile's `[[scene.boxes]]`, a `--scene` file or NAME.scene.toml beside the
program; a box is an object to pick, or with `fixed = true` an obstacle that
nothing may touch.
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
        self._call(pybullet.setAdditionalSearchPath, pybullet_data.getDataPath())
        self._call(pybullet.setGravity, 0, 0, -9.81)
        self._call(pybullet.setTimeStep, self._dt)
        self.floor = self._call(pybullet.loadURDF, "plane.urdf")
        # Self-collision between all links but parent and child (excluding all ancestors would
        # exclude every pair of a serial arm); links that touch by design are filtered in _allowed.
        flags = pybullet.URDF_USE_SELF_COLLISION | pybullet.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        try:
            self.robot = self._call(pybullet.loadURDF, urdf_path(profile), useFixedBase=True, flags=flags)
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
        self._setpoint = [math.radians(a) for a in profile.start]
        self._velocity = [0.0] * len(self.arm)
        self._commanded = None
        self._arm_changed = self._gripper_changed = True
        self._contacts: set[tuple[int, int, int]] = set()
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
        self._read_joints = self.arm + self.gripper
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
        self._ignore_contacts_by_design()

    def _ignore_contacts_by_design(self) -> None:
        """No collision at all (not only no alarm) between links that touch by design: parts of
        one rigid body, bodies joined by one joint, and the parts of the hand."""
        links = sorted(self.link_names)
        for n, a in enumerate(links):
            for b in links[n + 1:]:
                if self._neighbours(a, b) or (a in self._hand_links and b in self._hand_links):
                    self.p.setCollisionFilterPair(self.robot, self.robot, a, b, 0, physicsClientId=self.client)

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
        self._call(p.changeDynamics, body, -1, lateralFriction=_GRIP_FRICTION)
        self._boxes[body] = box

    def _gripper_position(self, ratio: float) -> float:
        """A finger joint's position for an opening in %: 0 closed (lower limit), 100 open (upper)."""
        lower, upper, _ = self._limits[self.gripper[0]]
        return lower + (upper - lower) * ratio / 100.0

    # ---- the Backend interface --------------------------------------------------------------

    def command(self, joints: tuple[float, ...], gripper: float) -> None:
        # PyBullet's motors keep their targets: a setpoint that has not changed is not sent again.
        if joints is not self._commanded:
            self._commanded = joints
            target = [v * _RADIANS for v in joints]
            rate = 1.0 / self._dt
            self._velocity = [(b - a) * rate for a, b in zip(self._setpoint, target)]
            self._setpoint = target
            self._arm_changed = True
        elif self._arm_changed and any(self._velocity):  # the arm has stopped: no more feed-forward
            self._velocity = [0.0] * len(self._velocity)
        else:
            self._arm_changed = False
        if gripper != self._gripper_ratio:
            self._gripper_ratio = gripper
            self._gripper_changed = True

    def step(self, dt: float) -> None:
        p, client = self.p, self.client
        try:
            if self._arm_changed:
                p.setJointMotorControlArray(self.robot, self.arm, p.POSITION_CONTROL, targetPositions=self._setpoint,
                                            targetVelocities=self._velocity, forces=self._forces, physicsClientId=client)
            if self._gripper_changed and self.gripper:
                position = self._gripper_position(self._gripper_ratio)
                p.setJointMotorControlArray(self.robot, self.gripper, p.POSITION_CONTROL,
                                            targetPositions=[position] * len(self.gripper),
                                            forces=self._grip_force, physicsClientId=client)
                self._gripper_changed = False
            p.stepSimulation(physicsClientId=client)
            self._read()
            self._watch_contacts()
        except p.error as e:
            if not p.isConnected(physicsClientId=client):
                raise BackendError("the simulator window was closed") from None
            raise BackendError(f"the simulator failed: {e}") from None

    def _read(self) -> None:
        p = self.p
        states = p.getJointStates(self.robot, self._read_joints, physicsClientId=self.client)
        n = len(self.arm)
        self._joints = tuple([s[0] * _DEGREES for s in states[:n]])
        if self.gripper:
            lower, upper, _ = self._limits[self.gripper[0]]
            self._opening = 100.0 * (states[n][0] - lower) / (upper - lower)
        else:
            self._opening = 0.0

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

    def _allowed(self, other: int, link: int, other_link: int) -> bool:
        if other == self.robot:  # pairs that touch by design do not collide at all (_ignore_contacts_by_design)
            return False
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

    def render(self, width: int = 640, height: int = 480):
        """An RGB picture of the scene (numpy array, height × width × 3), by the software renderer."""
        import numpy as np

        p = self.p
        view = p.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=[0.3, 0.0, 0.25], distance=1.6, yaw=50,
                                                   pitch=-25, roll=0, upAxisIndex=2)
        projection = p.computeProjectionMatrixFOV(fov=50, aspect=width / height, nearVal=0.05, farVal=5.0)
        _, _, rgba, _, _ = p.getCameraImage(width, height, view, projection, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=self.client)
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]


__all__ = ["Box", "SceneError", "SimBackend", "read_scene", "parse_boxes", "ALARM_COLLISION"]
