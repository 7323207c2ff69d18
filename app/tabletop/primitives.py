"""The robot API that CaP-style programs see, with CaP's names, signatures and semantics.

Perception reads the simulator's ground truth; actions drive the simulated arm. The helpers
that CaP writes on demand through its function generator (``get_obj_positions_np``,
``make_line``, ...) are provided natively here. The child programs (``parse_obj_name`` and
friends) are LLM calls and live in ``app.tabletop.lmp``.

With ``env`` a `TabletopEnv` holding a scene (see app.tabletop.env):

    api = TabletopAPI(env, max_actions=10)
    api.put_first_on_second('red block', 'blue bowl')
    api.get_corner_name(api.get_obj_pos('red block'))
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import LineString

from app.tabletop.env import (
    COLORS,
    NAMED_PLACES,
    WORKSPACE_X_M,
    WORKSPACE_Y_M,
    TabletopEnv,
    object_color,
)

# CaP's orders for get_corner_name / get_side_name; positions follow the same order.
CORNER_ORDER = ("top left corner", "top right corner", "bottom right corner", "bottom left corner")
SIDE_ORDER = ("top side", "right side", "bottom side", "left side")
WORKSPACE_MIN_XY = np.array([WORKSPACE_X_M[0], WORKSPACE_Y_M[0]])
WORKSPACE_MAX_XY = np.array([WORKSPACE_X_M[1], WORKSPACE_Y_M[1]])


class RobotActionLimitExceeded(BaseException):
    """The program asked for more robot actions than the episode allows.

    A BaseException so that a program's own ``except Exception`` cannot swallow it."""


class TabletopAPI:
    """The functions robot code calls, bound to one scene. ``actions`` and ``said`` record
    what the program did."""

    def __init__(self, env: TabletopEnv, *, max_actions: int = 200) -> None:
        self.env = env
        self.max_actions = max_actions
        self.object_names = list(env.object_names)
        self.actions: list[dict] = []
        self.said: list[str] = []

    # ---- perception (env_utils) --------------------------------------------------------------
    def get_obj_names(self) -> list[str]:
        return list(self.object_names)

    def is_obj_visible(self, obj_name: str) -> bool:
        return self._canonical(obj_name) in self.object_names

    def denormalize_xy(self, pos_normalized) -> np.ndarray:
        """Unit square to the workspace: [0, 0] is the bottom left, [1, 1] the top right."""
        return np.asarray(pos_normalized, dtype=float) * (WORKSPACE_MAX_XY - WORKSPACE_MIN_XY) \
            + WORKSPACE_MIN_XY

    def get_obj_pos(self, obj_name: str) -> np.ndarray:
        """xy of an object, or of a named place ('top left corner', 'middle', ...)."""
        name = self._canonical(obj_name)
        if name in NAMED_PLACES:
            return np.array(NAMED_PLACES[name], dtype=float)
        if name in self.object_names:
            return self.env.object_xy(name)
        raise ValueError(f"unknown object {obj_name!r}; objects are {self.object_names} "
                         f"and places are {list(NAMED_PLACES)}")

    def get_bbox(self, obj_name: str) -> np.ndarray:
        """Axis-aligned footprint (min_x, min_y, max_x, max_y), metres."""
        name = self._canonical(obj_name)
        if name not in self.object_names:
            raise ValueError(f"unknown object {obj_name!r}; objects are {self.object_names}")
        lo, hi = self.env.object_aabb(name)
        return np.array([lo[0], lo[1], hi[0], hi[1]])

    def get_color(self, obj_name: str):
        """RGBA (0..1) of the object's colour, as in CaP's palette."""
        for color, rgba in COLORS.items():
            if color in obj_name:
                return rgba
        return object_color(obj_name)

    def get_corner_positions(self) -> np.ndarray:
        return np.array([NAMED_PLACES[n] for n in CORNER_ORDER], dtype=float)

    def get_side_positions(self) -> np.ndarray:
        return np.array([NAMED_PLACES[n] for n in SIDE_ORDER], dtype=float)

    def get_corner_name(self, pos) -> str:
        return CORNER_ORDER[self.get_closest_idx(self.get_corner_positions(), pos)]

    def get_side_name(self, pos) -> str:
        return SIDE_ORDER[self.get_closest_idx(self.get_side_positions(), pos)]

    # ---- actions (ctrl_utils) ----------------------------------------------------------------
    def put_first_on_second(self, arg1, arg2) -> None:
        """Pick the first (name or xy) and place it on the second (name or xy)."""
        pick_xy = self._target_xy(arg1, "first")
        place_xy = self._target_xy(arg2, "second")
        self._count_action()
        action = self.env.pick_place(pick_xy, place_xy).as_dict()
        action["name"] = "put_first_on_second"
        action["args"] = [_describe(arg1), _describe(arg2)]
        self.actions.append(action)

    def point_gripper_to(self, pos) -> None:
        """Point the gripper at a place (name or xy)."""
        xy = self._target_xy(pos, "pos")
        self._count_action()
        action = self.env.point_to(xy).as_dict()
        action["args"] = [_describe(pos)]
        self.actions.append(action)

    def stack_objects_in_order(self, object_names) -> None:
        """Stack the objects, the first at the bottom."""
        if isinstance(object_names, str):
            object_names = [object_names]
        names = list(object_names)
        for below, above in zip(names, names[1:]):
            self.put_first_on_second(above, below)

    def say(self, msg) -> None:
        self.said.append(str(msg))

    # ---- helpers CaP generates with fgen -----------------------------------------------------
    def get_obj_positions_np(self, obj_names) -> np.ndarray:
        if isinstance(obj_names, str):
            obj_names = [obj_names]
        return np.array([self.get_obj_pos(n) for n in obj_names], dtype=float).reshape(-1, 2)

    def get_all_object_positions_np(self, obj_names=None) -> np.ndarray:
        return self.get_obj_positions_np(self.object_names if obj_names is None else obj_names)

    @staticmethod
    def get_closest_idx(points, point) -> int:
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return int(np.argmin(np.linalg.norm(points - np.asarray(point, dtype=float)[:2], axis=1)))

    @staticmethod
    def make_line(start, end) -> LineString:
        return LineString([tuple(np.asarray(start, dtype=float)[:2]),
                           tuple(np.asarray(end, dtype=float)[:2])])

    @staticmethod
    def interpolate_pts_on_line(line, n) -> np.ndarray:
        """``n`` evenly spaced points on ``line``, both ends included."""
        n = int(n)
        if n == 1:
            return np.array([line.interpolate(0.5, normalized=True).coords[0]])
        return np.array([line.interpolate(t, normalized=True).coords[0]
                         for t in np.linspace(0, 1, n)])

    @staticmethod
    def get_center_np(pts) -> np.ndarray:
        return np.mean(np.asarray(pts, dtype=float).reshape(-1, 2), axis=0)

    @staticmethod
    def get_box_area(bbox) -> float:
        b = np.asarray(bbox, dtype=float).reshape(-1)
        return float((b[2] - b[0]) * (b[3] - b[1]))

    # ---- plumbing ----------------------------------------------------------------------------
    def functions(self) -> dict:
        """The names robot code sees, bound to this scene."""
        names = ("get_obj_names", "is_obj_visible", "denormalize_xy", "get_obj_pos", "get_bbox",
                 "get_color", "get_corner_positions", "get_side_positions", "get_corner_name",
                 "get_side_name", "put_first_on_second", "point_gripper_to",
                 "stack_objects_in_order", "say", "get_obj_positions_np",
                 "get_all_object_positions_np", "get_closest_idx", "make_line",
                 "interpolate_pts_on_line", "get_center_np", "get_box_area")
        return {n: getattr(self, n) for n in names}

    def _canonical(self, obj_name) -> str:
        if not isinstance(obj_name, str):
            raise TypeError(f"object name must be a string, got {type(obj_name).__name__}")
        name = obj_name.strip()
        if name in self.object_names or name in NAMED_PLACES:
            return name
        cleaned = " ".join(w for w in name.lower().replace("_", " ").split() if w != "the")
        return cleaned

    def _target_xy(self, arg, what: str) -> np.ndarray:
        if isinstance(arg, str):
            return self.get_obj_pos(arg)
        try:
            xy = np.asarray(arg, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise TypeError(f"{what} must be an object name or an [x, y] position, got {arg!r}")
        if xy.size not in (2, 3) or not np.all(np.isfinite(xy)):
            raise ValueError(f"{what} must be an object name or one [x, y] position, got {arg!r}")
        return np.clip(xy[:2], WORKSPACE_MIN_XY, WORKSPACE_MAX_XY)

    def _count_action(self) -> None:
        if len(self.actions) >= self.max_actions:
            raise RobotActionLimitExceeded(
                f"the program asked for more than {self.max_actions} robot actions")


def _describe(arg):
    if isinstance(arg, str):
        return arg
    try:
        return [round(float(v), 4) for v in np.asarray(arg, dtype=float).reshape(-1)]
    except (TypeError, ValueError):
        return repr(arg)
