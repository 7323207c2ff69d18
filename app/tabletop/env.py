"""The headless PyBullet tabletop: a Franka Panda with a suction gripper, blocks and bowls.

What it models (facts in ``shared/TABLETOP.md``): a table whose top is z = 0, the arm's base at
the origin facing -y, the workspace x in [-0.3, 0.3], y in [-0.8, -0.2], 4 cm blocks and bowls
fixed to the table in ten colours, and CaP's scripted pick and place (hover at 0.2 m, pick,
place by descending until contact, release, go home).

The gripper holds what it touches: when the closed fingertips touch a movable object, a fixed
constraint is made between the hand and the object in their relative pose at that moment (the
Ravens suction model). Objects only ever move by physics.

One ``TabletopEnv`` holds one physics client. The robot and the table are built once; a scene's
objects are created by ``set_scene`` and its initial state saved, so ``reset`` is a
``restoreState`` (tens of microseconds), not a reload.

    >>> env = TabletopEnv()
    >>> env.set_scene([{"name": "red block", "position": [0.0, -0.5]},
    ...                {"name": "blue bowl", "position": [0.1, -0.4]}])
    >>> env.pick_place(env.object_xy("red block"), env.object_xy("blue bowl")).held
    'red block'
    >>> env.reset()          # back to the initial state of the scene
    >>> [round(float(v), 2) for v in env.object_xy("red block")]
    [0.0, -0.5]
    >>> env.close()
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet_data

from app.tabletop.pybullet_quiet import pybullet as p

# ---- the world, in metres, seconds, kilograms -------------------------------------------------
TIME_STEP_S = 1.0 / 480.0
GRAVITY_MPS2 = -9.8
SOLVER_ITERATIONS = 10  # enough for resting stacks of 4 blocks; the default 50 costs 2x per step

WORKSPACE_X_M = (-0.3, 0.3)
WORKSPACE_Y_M = (-0.8, -0.2)
WORKSPACE_Z_M = (0.0, 0.15)
WORKSPACE_CENTER_XY_M = (0.0, -0.5)

HOVER_Z_M = 0.2  # tool-tip height when travelling
PICK_Z_M = 0.025  # lowest tool-tip height when picking
PLACE_START_Z_M = 0.15  # tool-tip height from which a place descends until contact
HOME_XYZ_M = (0.0, -0.5, 0.2)

BLOCK_HALF_EXTENT_M = 0.02
BLOCK_MASS_KG = 0.01
BOWL_OUTER_RADIUS_M = 0.065
BOWL_WALL_THICKNESS_M = 0.008
BOWL_WALL_HEIGHT_M = 0.035
BOWL_FLOOR_THICKNESS_M = 0.006
BOWL_WALL_SEGMENTS = 12  # + the floor = 13 shapes; pybullet 3.2.7 segfaults above 16
PLATE_RADIUS_M = 0.08
PLATE_THICKNESS_M = 0.01

# Named places, 5 cm inside the workspace edges. "Top" is +y (far from the robot), "right" is +x.
NAMED_PLACES: dict[str, tuple[float, float]] = {
    "top left corner": (-0.25, -0.25),
    "top side": (0.0, -0.25),
    "top right corner": (0.25, -0.25),
    "left side": (-0.25, -0.5),
    "middle": (0.0, -0.5),
    "right side": (0.25, -0.5),
    "bottom left corner": (-0.25, -0.75),
    "bottom side": (0.0, -0.75),
    "bottom right corner": (0.25, -0.75),
}
CORNER_NAMES = ("top left corner", "top right corner", "bottom left corner", "bottom right corner")
SIDE_NAMES = ("top side", "left side", "right side", "bottom side")

# CaP's palette (RGBA, 0..1), in the order of TABLETOP.md.
COLORS: dict[str, tuple[float, float, float, float]] = {
    "blue": (78 / 255, 121 / 255, 167 / 255, 1.0),
    "red": (255 / 255, 87 / 255, 89 / 255, 1.0),
    "green": (89 / 255, 169 / 255, 79 / 255, 1.0),
    "orange": (242 / 255, 142 / 255, 43 / 255, 1.0),
    "yellow": (237 / 255, 201 / 255, 72 / 255, 1.0),
    "purple": (176 / 255, 122 / 255, 161 / 255, 1.0),
    "pink": (255 / 255, 157 / 255, 167 / 255, 1.0),
    "cyan": (118 / 255, 183 / 255, 178 / 255, 1.0),
    "brown": (156 / 255, 117 / 255, 95 / 255, 1.0),
    "gray": (186 / 255, 176 / 255, 172 / 255, 1.0),
}
UNKNOWN_COLOR = (0.5, 0.5, 0.5, 1.0)
OBJECT_KINDS = ("block", "bowl", "plate")
TABLE_COLOR = (0.85, 0.82, 0.76, 1.0)

# ---- the arm ----------------------------------------------------------------------------------
PANDA_URDF = "franka_panda/panda.urdf"
# On a 5 cm riser at the origin: from table height the Panda cannot point its tool straight
# down at the top side (0, -0.25), 25 cm in front of its base, without folding into a limit.
ROBOT_BASE_XYZ_M = (0.0, 0.0, 0.05)
MAX_JOINT_SPEED_RAD_S = 3.0
IK_BRANCH_JUMP_RAD = 1.0  # a fallback IK answer farther than this from the seed is refused
ARM_JOINTS = tuple(range(7))
FINGER_JOINTS = (9, 10)
HAND_LINKS = (8, 9, 10)  # hand and the two fingers: what touches objects
TOOL_LINK = 11  # panda_grasptarget, between the fingertips
FINGERTIP_BELOW_TOOL_LINK_M = 0.0113  # closed fingertips reach this far below the tool link
ARM_LOWER = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
ARM_UPPER = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
ARM_REST = (-math.pi / 2, 0.0, 0.0, -2.0, 0.0, 2.0, math.pi / 4)  # facing -y
IK_SEEDS = (ARM_REST, (-math.pi / 2, 0.6, 0.0, -1.6, 0.0, 2.2, math.pi / 4),
            (-math.pi / 2, 0.4, 0.0, -2.6, 0.0, 3.0, math.pi / 4))
IK_TOLERANCE_M = 0.002
ARM_FORCE_N = 240.0
ARM_POSITION_GAIN = 0.35
FINGER_FORCE_N = 40.0
TOOL_DOWN_QUAT = p.getQuaternionFromEuler((math.pi, 0.0, 0.0))

TRAVEL_SPEED_MPS = 1.5
DESCEND_SPEED_MPS = 1.0
CONTACT_SPEED_MPS = 0.15  # the last centimetres before an expected contact
APPROACH_CLEARANCE_M = 0.015  # where the slow approach starts above the expected surface
WAYPOINT_STEPS = 8  # IK solved every this many steps, joints interpolated in between
SETTLE_MAX_STEPS = 60
SETTLE_TOLERANCE_M = 0.003
RELEASE_SETTLE_STEPS = 12


def object_kind(name: str) -> str:
    """The kind of an object from its name: ``"red block"`` -> ``"block"``."""
    kind = name.rsplit(" ", 1)[-1]
    if kind not in OBJECT_KINDS:
        raise ValueError(f"object name {name!r} must end with one of {', '.join(OBJECT_KINDS)}")
    return kind


def object_color(name: str) -> tuple[float, float, float, float]:
    """The RGBA colour of an object from its name; unknown colour words get a neutral gray."""
    for color, rgba in COLORS.items():
        if color in name.split(" ")[0].lower():
            return rgba
    return UNKNOWN_COLOR


@dataclass
class SceneObject:
    name: str
    kind: str
    body: int
    movable: bool


@dataclass
class Action:
    """One robot action, as recorded in an episode's result."""

    name: str
    pick: list[float] | None = None
    place: list[float] | None = None
    held: str | None = None
    target: list[float] | None = None
    sim_steps: int = 0

    def as_dict(self) -> dict:
        out = {"name": self.name}
        for key in ("pick", "place", "held", "target"):
            value = getattr(self, key)
            if value is not None or key == "held" and self.name == "pick_place":
                out[key] = value
        out["sim_steps"] = self.sim_steps
        return out


@dataclass
class _Shapes:
    """Collision/visual shapes made once per physics client and shared by all bodies."""

    block_collision: int = -1
    bowl_collision: int = -1
    plate_collision: int = -1
    visuals: dict = field(default_factory=dict)  # (kind, rgba) -> visual shape id


class TabletopEnv:
    """The tabletop scene in its own PyBullet DIRECT client. Not thread-safe; one per process."""

    def __init__(self) -> None:
        self.client = p.connect(p.DIRECT)
        self._ik_client: int | None = None  # a kinematic twin of the arm for IK
        self._shapes = _Shapes()
        self.objects: dict[str, SceneObject] = {}
        self._by_body: dict[int, SceneObject] = {}
        self._initial_state: int | None = None
        self.scene_key: tuple | None = None  # which scene set_scene built last
        self._held: SceneObject | None = None
        self._grip_constraint: int | None = None
        self._held_offset_xy = np.zeros(2)
        self._held_bottom_below_tip_m = 0.0
        self.sim_steps = 0
        self._build_world()

    # ---- construction ------------------------------------------------------------------------
    def _build_world(self) -> None:
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setTimeStep(TIME_STEP_S, physicsClientId=c)
        p.setGravity(0, 0, GRAVITY_MPS2, physicsClientId=c)
        p.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, physicsClientId=c)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=c)
        self._shapes = _Shapes()
        self.objects.clear()
        self._by_body.clear()
        self._initial_state = None
        self.scene_key = None
        self._held = None
        self._grip_constraint = None

        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        table_visual = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.5, 0.45, 0.001], rgbaColor=TABLE_COLOR,
            visualFramePosition=[0, -0.4, -0.001], physicsClientId=c)
        self.table = p.createMultiBody(0, plane, table_visual, [0, 0, 0], physicsClientId=c)
        p.changeDynamics(self.table, -1, lateralFriction=0.6, physicsClientId=c)

        self.robot = p.loadURDF(
            PANDA_URDF, ROBOT_BASE_XYZ_M, [0, 0, 0, 1], useFixedBase=True, flags=p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES, physicsClientId=c)
        for link in HAND_LINKS:
            p.changeDynamics(self.robot, link, lateralFriction=1.0, physicsClientId=c)
        if self._ik_client is None:
            self._ik_client = p.connect(p.DIRECT)
            p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self._ik_client)
            self._ik_robot = p.loadURDF(PANDA_URDF, ROBOT_BASE_XYZ_M, [0, 0, 0, 1], useFixedBase=True,
                                        physicsClientId=self._ik_client)
        for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c)):
            # the arm never reaches the table (the tip stops at PICK_Z_M); skipping these
            # pairs saves a third of each step
            p.setCollisionFilterPair(self.robot, self.table, link, -1, 0, physicsClientId=c)
        q_home = self._solve_ik(np.array(HOME_XYZ_M), seed=np.array(ARM_REST), iterations=6)
        for j, q in zip(ARM_JOINTS, q_home):
            p.resetJointState(self.robot, j, q, physicsClientId=c)
        self._home_q = q_home
        for j in FINGER_JOINTS:
            p.resetJointState(self.robot, j, 0.0, physicsClientId=c)
        self._command_arm(self._home_q)
        p.setJointMotorControlArray(
            self.robot, FINGER_JOINTS, p.POSITION_CONTROL, targetPositions=[0.0, 0.0],
            forces=[FINGER_FORCE_N] * 2, physicsClientId=c)
        self._empty_state = p.saveState(physicsClientId=c)

    def reload(self) -> None:
        """Rebuild the whole world from scratch (the slow path ``reset`` avoids)."""
        scene = self.scene_spec()
        self._build_world()
        if scene:
            self.set_scene(scene)

    def _visual(self, kind: str, rgba) -> int:
        key = (kind, tuple(rgba))
        if key in self._shapes.visuals:
            return self._shapes.visuals[key]
        c = self.client
        if kind == "block":
            vid = p.createVisualShape(p.GEOM_BOX, halfExtents=[BLOCK_HALF_EXTENT_M] * 3,
                                      rgbaColor=rgba, physicsClientId=c)
        elif kind == "plate":
            vid = p.createVisualShape(p.GEOM_CYLINDER, radius=PLATE_RADIUS_M,
                                      length=PLATE_THICKNESS_M, rgbaColor=rgba,
                                      visualFramePosition=[0, 0, PLATE_THICKNESS_M / 2],
                                      physicsClientId=c)
        else:
            types, kw = _bowl_parts()
            vid = p.createVisualShapeArray(
                shapeTypes=types, rgbaColors=[rgba] * len(types), physicsClientId=c, **kw)
        self._shapes.visuals[key] = vid
        return vid

    def _collision(self, kind: str) -> int:
        c = self.client
        s = self._shapes
        if kind == "block":
            if s.block_collision < 0:
                s.block_collision = p.createCollisionShape(
                    p.GEOM_BOX, halfExtents=[BLOCK_HALF_EXTENT_M] * 3, physicsClientId=c)
            return s.block_collision
        if kind == "plate":
            if s.plate_collision < 0:
                s.plate_collision = p.createCollisionShape(
                    p.GEOM_CYLINDER, radius=PLATE_RADIUS_M, height=PLATE_THICKNESS_M,
                    collisionFramePosition=[0, 0, PLATE_THICKNESS_M / 2], physicsClientId=c)
            return s.plate_collision
        if s.bowl_collision < 0:
            types, kw = _bowl_parts(collision=True)
            s.bowl_collision = p.createCollisionShapeArray(
                shapeTypes=types, physicsClientId=c, **kw)
        return s.bowl_collision

    def set_scene(self, objects: list[dict]) -> None:
        """Replace the scene's objects with ``objects`` ([{"name", "position": [x, y]}, ...])
        and save that as the initial state that ``reset`` returns to."""
        c = self.client
        if self._grip_constraint is not None:
            self._release()
        for obj in self.objects.values():
            p.removeBody(obj.body, physicsClientId=c)
        self.objects.clear()
        self._by_body.clear()
        p.restoreState(self._empty_state, physicsClientId=c)
        if self._initial_state is not None:
            p.removeState(self._initial_state, physicsClientId=c)
            self._initial_state = None
        for spec in objects:
            name = spec["name"]
            if name in self.objects:
                raise ValueError(f"object {name!r} appears twice in the scene")
            kind = object_kind(name)
            x, y = (float(v) for v in spec["position"][:2])
            yaw = float(spec.get("yaw", 0.0))
            movable = kind == "block"
            z = BLOCK_HALF_EXTENT_M if kind == "block" else 0.0
            body = p.createMultiBody(
                BLOCK_MASS_KG if movable else 0.0, self._collision(kind),
                self._visual(kind, object_color(name)), [x, y, z],
                p.getQuaternionFromEuler([0, 0, yaw]), useMaximalCoordinates=movable,
                physicsClientId=c)
            if movable:
                p.changeDynamics(body, -1, lateralFriction=0.8, spinningFriction=0.001,
                                 activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                                 physicsClientId=c)
            obj = SceneObject(name, kind, body, movable)
            self.objects[name] = obj
            self._by_body[body] = obj
        self._step(6)  # let contacts form so the saved state is at rest
        self.sim_steps = 0
        self._initial_state = p.saveState(physicsClientId=c)
        self.scene_key = scene_key(objects)

    def reset(self) -> None:
        """Return to the scene's initial state (``restoreState``; no reload)."""
        if self._grip_constraint is not None:
            self._release()
        if self._initial_state is None:
            p.restoreState(self._empty_state, physicsClientId=self.client)
        else:
            p.restoreState(self._initial_state, physicsClientId=self.client)
        self._command_arm(self._home_q)
        self.sim_steps = 0

    def scene_spec(self) -> list[dict]:
        """The scene's objects with their current xy, in the form ``set_scene`` takes."""
        return [{"name": n, "position": [round(float(v), 4) for v in self.object_xyz(n)[:2]]}
                for n in self.objects]

    # ---- state -------------------------------------------------------------------------------
    @property
    def object_names(self) -> list[str]:
        return list(self.objects)

    def object_xyz(self, name: str) -> np.ndarray:
        body = self._object(name).body
        return np.array(p.getBasePositionAndOrientation(body, physicsClientId=self.client)[0])

    def object_xy(self, name: str) -> np.ndarray:
        return self.object_xyz(name)[:2]

    def object_aabb(self, name: str) -> np.ndarray:
        """Axis-aligned bounding box as [[min x, y, z], [max x, y, z]]."""
        return np.array(p.getAABB(self._object(name).body, physicsClientId=self.client))

    def object_poses(self) -> dict[str, dict]:
        out = {}
        for name, obj in self.objects.items():
            pos, quat = p.getBasePositionAndOrientation(obj.body, physicsClientId=self.client)
            out[name] = {"position": [round(v, 4) for v in pos],
                         "orientation": [round(v, 4) for v in quat]}
        return out

    def tool_xyz(self) -> np.ndarray:
        state = p.getLinkState(self.robot, TOOL_LINK, computeForwardKinematics=True,
                               physicsClientId=self.client)
        return np.array(state[4]) - [0, 0, FINGERTIP_BELOW_TOOL_LINK_M]

    @property
    def held_object(self) -> str | None:
        return self._held.name if self._held else None

    def _object(self, name: str) -> SceneObject:
        try:
            return self.objects[name]
        except KeyError:
            raise KeyError(f"no object {name!r} in the scene; objects: {list(self.objects)}")

    # ---- motion ------------------------------------------------------------------------------
    def _solve_ik(self, tip_xyz: np.ndarray, seed: np.ndarray | None = None,
                  iterations: int = 2, max_iterations: int = 50) -> np.ndarray:
        """Joint angles that put the tool tip at ``tip_xyz`` pointing down.

        Solved on a kinematic twin of the arm in a second physics client, where the joints can
        be reset freely: damped least squares from ``seed`` (continuity), and if that ends in
        a poor branch (the Panda folds against a joint limit close to its base), from the
        canonical seeds too; the most accurate answer wins."""
        target = _tool_link_target(tip_xyz)
        seeds = [np.asarray(seed, dtype=float)] if seed is not None else []
        best_q, best_err = None, float("inf")
        for i, start in enumerate(seeds + list(IK_SEEDS)):
            q, err = self._ik_from(start, target, iterations if i == 0 else 4, max_iterations)
            if i > 0 and seeds and np.max(np.abs(q - seeds[0])) > IK_BRANCH_JUMP_RAD:
                continue  # another branch: the arm would swing through the scene to get there
            if err < best_err:
                best_q, best_err = q, err
            if best_err < IK_TOLERANCE_M:
                break
        return best_q

    def _ik_from(self, start, target, iterations: int, max_iterations: int):
        c, twin = self._ik_client, self._ik_robot
        q = np.asarray(start, dtype=float)
        for _ in range(iterations):
            p.resetJointStatesMultiDof(twin, ARM_JOINTS, [[float(v)] for v in q],
                                       physicsClientId=c)
            q = np.clip(np.array(p.calculateInverseKinematics(
                twin, TOOL_LINK, target, TOOL_DOWN_QUAT, maxNumIterations=max_iterations,
                residualThreshold=1e-6, physicsClientId=c)[:7]), ARM_LOWER, ARM_UPPER)
        p.resetJointStatesMultiDof(twin, ARM_JOINTS, [[float(v)] for v in q], physicsClientId=c)
        state = p.getLinkState(twin, TOOL_LINK, computeForwardKinematics=True, physicsClientId=c)
        tool_z_axis = np.array(p.getMatrixFromQuaternion(state[5]))[[2, 5, 8]]
        err = float(np.linalg.norm(np.array(state[4]) - target)
                    + 0.05 * np.linalg.norm(tool_z_axis - [0, 0, -1]))
        return q, err

    def _arm_q(self) -> np.ndarray:
        states = p.getJointStates(self.robot, ARM_JOINTS, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def _command_arm(self, q: np.ndarray) -> None:
        p.setJointMotorControlArray(
            self.robot, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=[float(v) for v in q],
            forces=[ARM_FORCE_N] * 7, positionGains=[ARM_POSITION_GAIN] * 7,
            physicsClientId=self.client)

    def _step(self, n: int = 1) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)
        self.sim_steps += n

    def move_tool(self, target_xyz, speed_mps: float = TRAVEL_SPEED_MPS,
                  stop_when=None) -> bool:
        """Move the tool tip in a straight line to ``target_xyz`` at ``speed_mps``.

        ``stop_when()`` is checked after every step; the motion stops where it first returns
        true, and the result says whether it did."""
        target = np.asarray(target_xyz, dtype=float)
        start = self.tool_xyz()
        distance = float(np.linalg.norm(target - start))
        n_steps = max(1, math.ceil(distance / (speed_mps * TIME_STEP_S)))
        n_waypoints = max(1, math.ceil(n_steps / WAYPOINT_STEPS))
        q_prev = self._arm_q()
        q_from = q_prev
        step = 0
        for w in range(1, n_waypoints + 1):
            q_to = self._solve_ik(start + (target - start) * (w / n_waypoints), seed=q_from,
                                  iterations=1, max_iterations=25)
            w_steps = round(n_steps * w / n_waypoints) - round(n_steps * (w - 1) / n_waypoints)
            joint_steps = float(np.max(np.abs(q_to - q_from))) / (MAX_JOINT_SPEED_RAD_S * TIME_STEP_S)
            w_steps = max(w_steps, math.ceil(joint_steps))
            for k in range(1, w_steps + 1):
                self._command_arm(q_from + (q_to - q_from) * (k / w_steps))
                self._step()
                step += 1
                if stop_when is not None and stop_when():
                    self._command_arm(self._arm_q())
                    return True
            q_from = q_to
        q_final = self._solve_ik(target, seed=q_from)
        self._command_arm(q_final)
        for _ in range(SETTLE_MAX_STEPS):
            self._step()
            if stop_when is not None and stop_when():
                self._command_arm(self._arm_q())
                return True
            if np.linalg.norm(self.tool_xyz() - target) < SETTLE_TOLERANCE_M:
                break
        return False

    # ---- gripper -----------------------------------------------------------------------------
    def _touching(self) -> SceneObject | None:
        """The object the fingertips touch now, if any."""
        for link in HAND_LINKS:
            for contact in p.getContactPoints(bodyA=self.robot, linkIndexA=link,
                                              physicsClientId=self.client):
                obj = self._by_body.get(contact[2])
                if obj is not None:
                    return obj
        return None

    def _held_touches_something(self) -> bool:
        body = self._held.body
        for contact in p.getContactPoints(bodyA=body, physicsClientId=self.client):
            if contact[2] != self.robot:
                return True
        return False

    def _grip(self, obj: SceneObject) -> bool:
        """Make the suction constraint with ``obj``; fixed objects (bowls) cannot be lifted."""
        if not obj.movable:
            return False
        c = self.client
        tool = p.getLinkState(self.robot, TOOL_LINK, computeForwardKinematics=True,
                              physicsClientId=c)
        tool_pos, tool_quat = tool[4], tool[5]
        obj_pos, obj_quat = p.getBasePositionAndOrientation(obj.body, physicsClientId=c)
        inv_pos, inv_quat = p.invertTransform(tool_pos, tool_quat)
        rel_pos, rel_quat = p.multiplyTransforms(inv_pos, inv_quat, obj_pos, obj_quat)
        self._grip_constraint = p.createConstraint(
            self.robot, TOOL_LINK, obj.body, -1, p.JOINT_FIXED, [0, 0, 0],
            parentFramePosition=rel_pos, childFramePosition=[0, 0, 0],
            parentFrameOrientation=rel_quat, physicsClientId=c)
        p.changeConstraint(self._grip_constraint, maxForce=50, physicsClientId=c)
        self._held = obj
        tip = self.tool_xyz()
        self._held_offset_xy = np.array(obj_pos[:2]) - tip[:2]
        aabb = self.object_aabb(obj.name)
        self._held_bottom_below_tip_m = float(tip[2] - aabb[0][2])
        return True

    def _release(self) -> None:
        if self._grip_constraint is not None:
            try:
                p.removeConstraint(self._grip_constraint, physicsClientId=self.client)
            except p.error:
                pass  # already gone with a restored state
        self._grip_constraint = None
        self._held = None

    def _surface_z(self, xy: np.ndarray, radius_m: float, ignore: SceneObject | None) -> float:
        """Top of the highest object whose footprint is within ``radius_m`` of ``xy``."""
        top = 0.0
        for obj in self.objects.values():
            if obj is ignore:
                continue
            lo, hi = self.object_aabb(obj.name)
            if (lo[0] - radius_m <= xy[0] <= hi[0] + radius_m
                    and lo[1] - radius_m <= xy[1] <= hi[1] + radius_m):
                top = max(top, float(hi[2]))
        return top

    # ---- primitives --------------------------------------------------------------------------
    def pick_place(self, pick_xy, place_xy) -> Action:
        """CaP's scripted pick and place between two table positions (xy, metres)."""
        start_steps = self.sim_steps
        pick_xy = np.asarray(pick_xy, dtype=float)[:2]
        place_xy = np.asarray(place_xy, dtype=float)[:2]
        action = Action("pick_place", pick=_round(pick_xy), place=_round(place_xy))

        # pick: hover, descend until the fingertips touch something, grip, lift
        self.move_tool([*pick_xy, HOVER_Z_M])
        surface = self._surface_z(pick_xy, 0.0, None)
        slow_from = max(PICK_Z_M, surface + APPROACH_CLEARANCE_M)
        touched: list[SceneObject] = []

        def touching() -> bool:
            obj = self._touching()
            if obj is not None:
                touched.append(obj)
                return True
            return False

        if not self.move_tool([*pick_xy, slow_from], DESCEND_SPEED_MPS, touching):
            self.move_tool([*pick_xy, PICK_Z_M], CONTACT_SPEED_MPS, touching)
        if touched and self._grip(touched[0]):
            action.held = touched[0].name
        self.move_tool([*pick_xy, HOVER_Z_M], DESCEND_SPEED_MPS)

        # place: travel, descend from PLACE_START_Z_M until the held object touches something
        tip_xy = place_xy - (self._held_offset_xy if self._held else 0.0)
        self.move_tool([*tip_xy, HOVER_Z_M])
        if self._held is not None:
            half_width = float(np.max(np.abs(self._held_offset_xy))) + BLOCK_HALF_EXTENT_M
            surface = self._surface_z(place_xy, half_width, self._held)
            below = self._held_bottom_below_tip_m
            lowest = below + 0.001
            stop = self._held_touches_something
        else:
            surface = self._surface_z(place_xy, 0.0, None)
            below = 0.0
            lowest = PICK_Z_M
            stop = lambda: self._touching() is not None  # noqa: E731
        # fast down to just above the expected surface (PLACE_START_Z_M or higher when a
        # stack is taller), then slowly until contact
        slow_from = min(max(lowest, surface + below + APPROACH_CLEARANCE_M), HOVER_Z_M)
        if not self.move_tool([*tip_xy, slow_from], DESCEND_SPEED_MPS, stop):
            self.move_tool([*tip_xy, lowest], CONTACT_SPEED_MPS, stop)
        self._release()
        self._step(RELEASE_SETTLE_STEPS)
        self.move_tool([*tip_xy, HOVER_Z_M], DESCEND_SPEED_MPS)
        self.move_tool(HOME_XYZ_M)
        action.sim_steps = self.sim_steps - start_steps
        return action

    def point_to(self, xy, z_m: float = 0.1) -> Action:
        """Move the tool tip above ``xy`` at height ``z_m`` (and stay there)."""
        start_steps = self.sim_steps
        xy = np.asarray(xy, dtype=float)[:2]
        self.move_tool([*xy, max(self.tool_xyz()[2], z_m)])
        self.move_tool([*xy, z_m], DESCEND_SPEED_MPS)
        action = Action("point_gripper_to", target=_round(xy))
        action.sim_steps = self.sim_steps - start_steps
        return action

    def settle(self, max_steps: int = 240) -> None:
        """Step until the movable objects are (nearly) at rest."""
        for _ in range(max_steps // 12):
            self._step(12)
            speeds = [np.linalg.norm(p.getBaseVelocity(o.body, physicsClientId=self.client)[0])
                      for o in self.objects.values() if o.movable]
            if not speeds or max(speeds) < 1e-3:
                return

    def close(self) -> None:
        for client in (self.client, self._ik_client):
            try:
                p.disconnect(physicsClientId=client)
            except (p.error, TypeError):
                pass


def _tool_link_target(tip_xyz) -> list[float]:
    """Where the tool link must be for the fingertips to be at ``tip_xyz`` (tool down)."""
    return [float(tip_xyz[0]), float(tip_xyz[1]), float(tip_xyz[2]) + FINGERTIP_BELOW_TOOL_LINK_M]


def scene_key(objects: list[dict]) -> tuple:
    """What identifies a scene: its objects and their initial poses."""
    return tuple((o["name"], *(float(v) for v in o["position"][:2]), float(o.get("yaw", 0.0)))
                 for o in objects)


def _round(xy) -> list[float]:
    return [round(float(v), 4) for v in xy]


def _bowl_parts(collision: bool = False):
    """A bowl from primitives: a floor disc and a ring of wall boxes (13 shapes)."""
    r_mid = BOWL_OUTER_RADIUS_M - BOWL_WALL_THICKNESS_M / 2
    seg_len = 2 * BOWL_OUTER_RADIUS_M * math.tan(math.pi / BOWL_WALL_SEGMENTS)
    types = [p.GEOM_CYLINDER]
    half_extents = [[0, 0, 0]]
    radii = [BOWL_OUTER_RADIUS_M - BOWL_WALL_THICKNESS_M]
    lengths = [BOWL_FLOOR_THICKNESS_M]
    positions = [[0, 0, BOWL_FLOOR_THICKNESS_M / 2]]
    orientations = [[0, 0, 0, 1]]
    for i in range(BOWL_WALL_SEGMENTS):
        angle = 2 * math.pi * i / BOWL_WALL_SEGMENTS
        types.append(p.GEOM_BOX)
        half_extents.append([BOWL_WALL_THICKNESS_M / 2, seg_len / 2, BOWL_WALL_HEIGHT_M / 2])
        radii.append(0)
        lengths.append(0)
        positions.append([r_mid * math.cos(angle), r_mid * math.sin(angle), BOWL_WALL_HEIGHT_M / 2])
        orientations.append(list(p.getQuaternionFromEuler([0, 0, angle])))
    key_pos = "collisionFramePositions" if collision else "visualFramePositions"
    key_orn = "collisionFrameOrientations" if collision else "visualFrameOrientations"
    kw = {"halfExtents": half_extents, "radii": radii, key_pos: positions, key_orn: orientations}
    kw["lengths"] = lengths
    return types, kw

