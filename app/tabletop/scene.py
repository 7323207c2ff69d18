"""Scene specifications and the seeded object sampler (CaP's spacing rules).

A scene is a list of objects ``[{"name": "red block", "position": [x, y]}, ...]``. Callers may
give names only, with a seed: ``{"objects": ["red block", "blue bowl"], "seed": 3}``; the
sampler then places them at least ``MIN_SPACING_M`` apart inside the reachable part of the
workspace and, when there are at most 7 objects, ``PLACE_CLEARANCE_M`` away from the corners
and sides (so a named place is free to put things on). 100 tries per object, then the whole
scene is drawn again.

    >>> normalize_scene({"objects": ["red block", "blue bowl"], "seed": 3})[0]["name"]
    'red block'
"""

from __future__ import annotations

import numpy as np

from app.tabletop.env import CORNER_NAMES, NAMED_PLACES, SIDE_NAMES, object_kind

MIN_SPACING_M = 0.15
PLACE_CLEARANCE_M = 0.10
CLEARANCE_MAX_OBJECTS = 7
SAMPLE_X_M = (-0.25, 0.25)  # the named places bound what the arm is asked to reach
# not closer than 30 cm to the robot's base: the Panda cannot point straight down much closer
# (a fact of our arm, not of CaP's UR5e)
SAMPLE_Y_M = (-0.75, -0.30)
TRIES_PER_OBJECT = 100
SCENE_REDRAWS = 200


class SceneError(ValueError):
    """A scene specification that cannot be built (bad name, impossible spacing)."""


def sample_positions(n: int, rng: np.random.Generator, *, min_spacing_m: float = MIN_SPACING_M,
                     clearance_m: float | None = None) -> list[tuple[float, float]]:
    """``n`` xy positions at least ``min_spacing_m`` apart, drawn with ``rng``."""
    if clearance_m is None:
        clearance_m = PLACE_CLEARANCE_M if n <= CLEARANCE_MAX_OBJECTS else 0.0
    keep_clear = np.array([NAMED_PLACES[k] for k in (*CORNER_NAMES, *SIDE_NAMES)])
    for _ in range(SCENE_REDRAWS):
        points: list[tuple[float, float]] = []
        for _ in range(n):
            for _ in range(TRIES_PER_OBJECT):
                xy = np.round([rng.uniform(*SAMPLE_X_M), rng.uniform(*SAMPLE_Y_M)], 4)
                if clearance_m and np.min(np.linalg.norm(keep_clear - xy, axis=1)) < clearance_m:
                    continue
                if all(np.hypot(xy[0] - q[0], xy[1] - q[1]) >= min_spacing_m for q in points):
                    points.append((float(xy[0]), float(xy[1])))
                    break
            else:
                break
        if len(points) == n:
            return points
    raise SceneError(f"cannot place {n} objects {min_spacing_m} m apart in the workspace")


def normalize_scene(scene) -> list[dict]:
    """Turn any accepted scene form into ``[{"name", "position": [x, y]}, ...]``.

    Accepted: a list of names or of ``{"name", "position"}`` dicts; or a dict with key
    ``objects`` holding such a list and an optional ``seed`` (default 0) for the names that
    have no position."""
    seed = 0
    if isinstance(scene, dict):
        if "objects" not in scene:
            raise SceneError("scene needs an 'objects' list, e.g. {\"objects\": [\"red block\"]}")
        seed = int(scene.get("seed", 0) or 0)
        items = scene["objects"]
    else:
        items = scene
    if not isinstance(items, (list, tuple)) or not items:
        raise SceneError("scene 'objects' must be a non-empty list of names or {name, position}")
    out: list[dict] = []
    missing: list[int] = []
    for item in items:
        if isinstance(item, str):
            entry = {"name": item}
        elif isinstance(item, dict) and isinstance(item.get("name"), str):
            entry = {"name": item["name"]}
            if item.get("position") is not None:
                pos = item["position"]
                if len(pos) < 2:
                    raise SceneError(f"position of {item['name']!r} must be [x, y]")
                entry["position"] = [float(pos[0]), float(pos[1])]
            if "yaw" in item:
                entry["yaw"] = float(item["yaw"])
        else:
            raise SceneError(f"scene object {item!r} must be a name or {{name, position}}")
        try:
            object_kind(entry["name"])
        except ValueError as exc:
            raise SceneError(str(exc)) from None
        if "position" not in entry:
            missing.append(len(out))
        out.append(entry)
    names = [o["name"] for o in out]
    if len(set(names)) != len(names):
        raise SceneError(f"scene objects must be distinct, got {names}")
    if missing:
        positions = sample_positions(len(out), np.random.default_rng(seed))
        for i in missing:
            out[i]["position"] = list(positions[i])
    return out
