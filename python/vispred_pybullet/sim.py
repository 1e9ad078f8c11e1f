"""The PyBullet side every world shares: a fresh simulation per call, the Franka Panda and its
motions, contacts, and the camera.

Why a fresh simulation per call: vispred asks a world to run a skill from a *handle*, which
must give the same outcome whatever was simulated before and after a restart
(docs/env-protocol.md §4). PyBullet keeps contact caches and solver warm starts between
steps, so a world reused across calls would answer the same handle differently depending on
its history. Each call therefore resets the simulation and rebuilds it from the handle
(about 50 ms with the Panda's meshes cached), steps it at 240 Hz with a fixed number of
solver iterations and warm starting off, and serialises the result (poses rounded to 1e-6).

The robot: a fixed-base Panda, driven in joint space — a Cartesian target goes through
``calculateInverseKinematics`` to joint positions that position control tracks — with the
gripper pointing down and its fingers closing along the world x axis (across the line the
objects stand on, so open fingers never reach a neighbour along it). A grasp is made by the
fingers: they close on the object under position control with a bounded force, and only when
both fingers touch it is a fixed constraint added, so that the object does not slip while the
arm moves fast. Releasing opens the fingers and removes the constraint.
"""

import math
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
import pybullet as p
import pybullet_data

Vec3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]

#: Physics rate and solver settings: fixed, so the same calls give the same states.
HZ = 240
SOLVER_ITERATIONS = 50

#: The Panda's arm joints, finger joints and the link between the fingertips.
ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
FINGER_JOINTS = (9, 10)
GRASP_LINK = 11
#: Joint limits of the arm (from panda.urdf), for the null-space IK.
LOWER = (-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671)
UPPER = (2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671)
REST = (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785)
#: Finger opening per finger (m), fully open.
FINGER_OPEN = 0.04
FINGER_FORCE = 40.0
#: Contact points at most this far apart (m) count as touching.
TOUCH = 5e-4
ARM_FORCE = 240.0

#: The gripper pointing down, fingers closing along world x.
DOWN = p.getQuaternionFromEuler((math.pi, 0.0, math.pi / 2))


def rounded(values: Iterable[float], digits: int = 6) -> List[float]:
    """Values rounded for a handle (and ``-0.0`` made ``0.0``, so equal states serialise equally)."""
    return [round(float(v), digits) + 0.0 for v in values]


class Sim:
    """One PyBullet client in DIRECT mode (no window), rebuilt for every call."""

    def __init__(self) -> None:
        self.client = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.robot = -1
        self.constraint: Optional[int] = None
        self.base: Tuple[int, ...] = ()

    # --- building ------------------------------------------------------------------------

    def reset(self) -> None:
        """An empty world with gravity and the fixed solver settings."""
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / HZ, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
            warmStartingFactor=0.0,
            physicsClientId=c,
        )
        self.robot = -1
        self.constraint = None
        self.base = ()

    def keep_base(self) -> None:
        """Marks the bodies built so far (the table and the robot) as the base that
        :meth:`clear` keeps."""
        c = self.client
        self.base = tuple(p.getBodyUniqueId(i, physicsClientId=c) for i in range(p.getNumBodies(physicsClientId=c)))

    def clear(self) -> None:
        """Removes every body but the base, and the grasp constraint. Loading the Panda costs
        more than a whole skill, so calls reuse it: its joints are reset by the caller, and
        removing the other bodies removes their contacts too (with warm starting off, nothing
        else carries over from one call to the next)."""
        c = self.client
        self.detach()
        bodies = [p.getBodyUniqueId(i, physicsClientId=c) for i in range(p.getNumBodies(physicsClientId=c))]
        for b in bodies:
            if b not in self.base:
                p.removeBody(b, physicsClientId=c)

    def box(
        self,
        half: Vec3,
        pos: Vec3,
        rgba: Sequence[float],
        mass: float = 0.0,
        collide: bool = True,
        orn: Quat = (0.0, 0.0, 0.0, 1.0),
        friction: float = 1.0,
    ) -> int:
        """A box body (mass 0: static); without ``collide`` it is only seen."""
        c = self.client
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c) if collide else -1
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(rgba), physicsClientId=c)
        body = p.createMultiBody(mass, shape, vis, pos, orn, physicsClientId=c)
        if collide:
            p.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=c)
        return body

    def cylinder(
        self, radius: float, height: float, pos: Vec3, rgba: Sequence[float], mass: float = 0.0, collide: bool = True
    ) -> int:
        """An upright cylinder body."""
        c = self.client
        shape = (
            p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=c) if collide else -1
        )
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=list(rgba), physicsClientId=c)
        body = p.createMultiBody(mass, shape, vis, pos, physicsClientId=c)
        if collide:
            p.changeDynamics(body, -1, lateralFriction=1.0, physicsClientId=c)
        return body

    def load_panda(self, base: Vec3, joints: Sequence[float]) -> int:
        """The Panda on its base, joints set (seven arm joints, then the two fingers)."""
        c = self.client
        # Cached graphics shapes: the meshes are parsed once per process, not once per call.
        flags = p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES
        self.robot = p.loadURDF("franka_panda/panda.urdf", base, useFixedBase=True, flags=flags, physicsClientId=c)
        for j in FINGER_JOINTS:
            p.changeDynamics(self.robot, j, lateralFriction=1.5, spinningFriction=0.01, physicsClientId=c)
        self.set_joints(joints)
        return self.robot

    def set_joints(self, joints: Sequence[float]) -> None:
        """Teleports the arm and fingers (at rest) and makes position control hold them."""
        c = self.client
        arm, fingers = list(joints[:7]), list(joints[7:9])
        for j, q in zip(ARM_JOINTS + FINGER_JOINTS, arm + fingers):
            p.resetJointState(self.robot, j, q, 0.0, physicsClientId=c)
        self._command_arm(arm)
        self._command_fingers(fingers[0])

    # --- reading -------------------------------------------------------------------------

    def joints(self) -> List[float]:
        """The nine joint positions (arm, then fingers)."""
        c = self.client
        return [p.getJointState(self.robot, j, physicsClientId=c)[0] for j in ARM_JOINTS + FINGER_JOINTS]

    def hand(self) -> Tuple[Vec3, Quat]:
        """The grasp point's pose (between the fingertips)."""
        s = p.getLinkState(self.robot, GRASP_LINK, computeForwardKinematics=True, physicsClientId=self.client)
        return tuple(s[4]), tuple(s[5])  # type: ignore[return-value]

    def finger_opening(self) -> float:
        """The mean opening per finger (m)."""
        j = self.joints()
        return (j[7] + j[8]) / 2.0

    def pose(self, body: int) -> Tuple[Vec3, Quat]:
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return tuple(pos), tuple(orn)  # type: ignore[return-value]

    def touching(self, a: int, b: int, link_a: Optional[int] = None) -> bool:
        """Whether bodies ``a`` (its link ``link_a`` if given) and ``b`` are in contact."""
        kw = {} if link_a is None else {"linkIndexA": link_a}
        points = p.getContactPoints(bodyA=a, bodyB=b, physicsClientId=self.client, **kw)
        return any(cp[8] <= TOUCH for cp in points)

    def contacts_of(self, body: int, ignore: Iterable[int] = ()) -> List[int]:
        """The bodies ``body`` touches, less ``ignore``. Bullet also reports points a little
        apart (within its contact margin, to be ready for them); only points at most
        :data:`TOUCH` apart count as touching."""
        skip = set(ignore)
        seen: List[int] = []
        for cp in p.getContactPoints(bodyA=body, physicsClientId=self.client):
            other = cp[2]
            if cp[8] <= TOUCH and other not in skip and other not in seen:
                seen.append(other)
        return seen

    # --- moving --------------------------------------------------------------------------

    def step(self, n: int) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)

    def _command_arm(self, q: Sequence[float]) -> None:
        p.setJointMotorControlArray(
            self.robot,
            list(ARM_JOINTS),
            p.POSITION_CONTROL,
            targetPositions=list(q),
            forces=[ARM_FORCE] * 7,
            positionGains=[0.3] * 7,
            velocityGains=[1.0] * 7,
            physicsClientId=self.client,
        )

    def _command_fingers(self, opening: float) -> None:
        p.setJointMotorControlArray(
            self.robot,
            list(FINGER_JOINTS),
            p.POSITION_CONTROL,
            targetPositions=[opening, opening],
            forces=[FINGER_FORCE, FINGER_FORCE],
            physicsClientId=self.client,
        )

    def ik(self, pos: Vec3, orn: Quat = DOWN) -> List[float]:
        """Arm joint positions that put the grasp point at ``pos`` with ``orn``."""
        q = p.calculateInverseKinematics(
            self.robot,
            GRASP_LINK,
            pos,
            orn,
            # Null-space IK needs one entry per movable joint, the fingers included.
            lowerLimits=list(LOWER) + [0.0, 0.0],
            upperLimits=list(UPPER) + [FINGER_OPEN, FINGER_OPEN],
            jointRanges=[u - lo for lo, u in zip(LOWER, UPPER)] + [FINGER_OPEN, FINGER_OPEN],
            restPoses=list(REST) + [FINGER_OPEN, FINGER_OPEN],
            # Waypoints are close together, so a few iterations from the current pose converge.
            maxNumIterations=40,
            residualThreshold=1e-4,
            physicsClientId=self.client,
        )
        return list(q[:7])

    def move(
        self,
        to: Vec3,
        speed: float = 0.4,
        watch: Optional[Tuple[int, Sequence[int]]] = None,
        settle: int = 120,
    ) -> Optional[int]:
        """Moves the grasp point in a straight line to ``to`` at ``speed`` m/s (IK at each
        waypoint, every 4 steps), then waits up to ``settle`` steps for the arm to arrive. With
        ``watch = (body, ignore)`` it stops at the first contact of ``body`` with a body not in
        ``ignore`` and returns that body."""
        start, _ = self.hand()
        dist = math.dist(start, to)
        per = 8
        steps = max(per, int(math.ceil(dist / speed * HZ)))
        for k in range(per, steps + per, per):
            f = min(1.0, k / steps)
            target = tuple(a + (b - a) * f for a, b in zip(start, to))
            self._command_arm(self.ik(target))  # type: ignore[arg-type]
            self.step(per)
            hit = self._hit(watch)
            if hit is not None:
                return hit
        goal = self.ik(to)
        self._command_arm(goal)
        for _ in range(0, settle, per):
            self.step(per)
            hit = self._hit(watch)
            if hit is not None:
                return hit
            if self.hand_error(to) < 0.002:
                break
        return None

    def _hit(self, watch: Optional[Tuple[int, Sequence[int]]]) -> Optional[int]:
        if watch is None:
            return None
        hit = self.contacts_of(watch[0], watch[1])
        return hit[0] if hit else None

    def hand_error(self, to: Vec3) -> float:
        """How far the grasp point is from ``to`` (m)."""
        return math.dist(self.hand()[0], to)

    def open_fingers(self, steps: int = 60) -> None:
        self._command_fingers(FINGER_OPEN)
        self.step(steps)

    def close_fingers(self, steps: int = 90) -> None:
        self._command_fingers(0.0)
        self.step(steps)

    def attach(self, body: int) -> None:
        """Holds ``body`` where it is relative to the hand (after the fingers closed on it)."""
        c = self.client
        hand_pos, hand_orn = p.getLinkState(self.robot, GRASP_LINK, physicsClientId=c)[4:6]
        body_pos, body_orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = p.invertTransform(hand_pos, hand_orn)
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, body_pos, body_orn)
        self.attach_at(body, tuple(rel_pos), tuple(rel_orn))  # type: ignore[arg-type]

    def attach_at(self, body: int, rel_pos: Vec3, rel_orn: Quat) -> None:
        """Holds ``body`` at ``rel_pos``/``rel_orn`` in the hand's frame."""
        self.constraint = p.createConstraint(
            self.robot,
            GRASP_LINK,
            body,
            -1,
            p.JOINT_FIXED,
            (0, 0, 0),
            rel_pos,
            (0, 0, 0),
            parentFrameOrientation=rel_orn,
            childFrameOrientation=(0, 0, 0, 1),
            physicsClientId=self.client,
        )
        p.changeConstraint(self.constraint, maxForce=400, physicsClientId=self.client)

    def relative(self, body: int) -> Tuple[Vec3, Quat]:
        """``body``'s pose in the hand's frame."""
        c = self.client
        hand_pos, hand_orn = p.getLinkState(self.robot, GRASP_LINK, physicsClientId=c)[4:6]
        body_pos, body_orn = p.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = p.invertTransform(hand_pos, hand_orn)
        rel = p.multiplyTransforms(inv_pos, inv_orn, body_pos, body_orn)
        return tuple(rel[0]), tuple(rel[1])  # type: ignore[return-value]

    def detach(self) -> None:
        if self.constraint is not None:
            p.removeConstraint(self.constraint, physicsClientId=self.client)
            self.constraint = None

    def place_body(self, body: int, pos: Vec3, orn: Quat) -> None:
        p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=self.client)

    # --- the camera ----------------------------------------------------------------------

    def camera(
        self, width: int, height: int, eye: Vec3, target: Vec3, fov: float = 40.0
    ) -> Tuple[bytes, "np.ndarray"]:
        """The camera image (RGB bytes, rows top first) and the segmentation buffer (body ids,
        -1 for the background, ``height`` × ``width``), from TinyRenderer (CPU)."""
        c = self.client
        view = p.computeViewMatrix(eye, target, (0, 0, 1), physicsClientId=c)
        proj = p.computeProjectionMatrixFOV(fov, width / height, 0.05, 5.0, physicsClientId=c)
        _, _, rgba, _, seg = p.getCameraImage(
            width,
            height,
            view,
            proj,
            renderer=p.ER_TINY_RENDERER,
            lightDirection=(0.4, -0.3, 1.0),
            shadow=0,
            physicsClientId=c,
        )
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)
        seg = np.asarray(seg, dtype=np.int64).reshape(height, width)
        return rgba[:, :, :3].tobytes(), seg

    def close(self) -> None:
        try:
            p.disconnect(physicsClientId=self.client)
        except p.error:
            pass


def home_joints(sim: Sim, home: Vec3) -> Tuple[List[float], List[float]]:
    """The arm's joints with the grasp point at ``home``, fingers open (IK from the rest
    pose, repeated from its own answer until it settles), and where the grasp point then is."""
    sim.reset()
    sim.load_panda((0.0, 0.0, 0.0), list(REST) + [FINGER_OPEN, FINGER_OPEN])
    q = sim.ik(home)
    for _ in range(8):
        sim.set_joints(q + [FINGER_OPEN, FINGER_OPEN])
        q = sim.ik(home)
    joints = rounded(q) + [FINGER_OPEN, FINGER_OPEN]
    sim.set_joints(joints)
    return joints, list(sim.hand()[0])


def mask_of(seg: "np.ndarray", body_to_index: Dict[int, int]) -> List[int]:
    """Per pixel (rows top first) 0, or 1 + the task position of the object whose body is
    seen there."""
    lut = np.zeros(int(max(body_to_index, default=0)) + 2, dtype=np.int64)
    for body, index in body_to_index.items():
        lut[body + 1] = index + 1
    flat = seg.reshape(-1)
    flat = np.where((flat >= -1) & (flat < len(lut) - 1), flat, -1)
    return lut[flat + 1].tolist()
