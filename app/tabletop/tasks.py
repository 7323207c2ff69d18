"""The evaluation tasks: CaP's 8 seen and 6 unseen instruction templates with success checks.

A task is reproducible from (template, attributes, seed): ``make_task`` fills the attributes
the caller left out from the seen or unseen lists, samples a scene, resamples scenes that make
the instruction impossible, ambiguous or already true, and resolves the referents ("the block
to the left of the red bowl") from that initial state. ``check_success`` judges final poses.

    >>> task = make_task("stack_on_place", {"place": "bottom side"}, seed=4)
    >>> task["objects"]
    ['gray bowl', 'brown block', 'purple bowl', 'brown bowl', 'cyan block']
    >>> task["query"].splitlines()[1]
    '# stack all the blocks on the bottom side.'

and after an episode, ``check_success(task, final_positions)`` ({name: [x, y, z]}).
"""

from __future__ import annotations

import string
from dataclasses import dataclass

import numpy as np

from app.tabletop.env import NAMED_PLACES, WORKSPACE_X_M
from app.tabletop.scene import SceneError, sample_positions

# Attribute splits (TABLETOP.md): seen (SA) and unseen (UA).
ATTRIBUTES: dict[str, dict[str, tuple[str, ...]]] = {
    "color": {"seen": ("blue", "red", "green", "orange", "yellow"),
              "unseen": ("pink", "cyan", "brown", "gray", "purple")},
    "place": {"seen": ("left side", "top left corner", "top side", "top right corner"),
              "unseen": ("bottom right corner", "bottom side", "bottom left corner")},
    "direction": {"seen": ("top", "left"), "unseen": ("bottom", "right")},
    "distance": {"seen": ("closest",), "unseen": ("farthest",)},
    "magnitude": {"seen": ("a little",), "unseen": ("a lot",)},
    "nth": {"seen": ("first", "second"), "unseen": ("third", "fourth")},
    "line": {"seen": ("horizontal", "vertical"), "unseen": ("diagonal",)},
}
SPLITS = ("seen", "unseen")
CORNERS = ("top left corner", "top right corner", "bottom left corner", "bottom right corner")
DIRECTION_VECTORS = {"left": (-1.0, 0.0), "right": (1.0, 0.0), "top": (0.0, 1.0),
                     "bottom": (0.0, -1.0)}
NTH_INDEX = {"first": 0, "second": 1, "third": 2, "fourth": 3}

# Success thresholds (TABLETOP.md).
ON_PLACE_OR_BOWL_M = 0.06
ON_BLOCK_M = 0.04
NEAR_PLACE_M = 0.05  # UI 1, 3, 5
LINE_SPREAD_M = 0.05
ON_TABLE_Z_M = 0.03  # a block's centre below this is on the table, not on another block
MAGNITUDE_SPLIT_M = (WORKSPACE_X_M[1] - WORKSPACE_X_M[0]) / 3  # "a little" vs "a lot"
REACH_X_M = (-0.27, 0.27)
REACH_Y_M = (-0.77, -0.23)
REFERENT_MARGIN_M = 0.03  # referents must win by this much, or the scene is resampled
SCENE_TRIES = 300


@dataclass(frozen=True)
class Template:
    id: str
    split: str  # "seen" (SI) or "unseen" (UI)
    text: str  # with {attribute} slots
    slots: tuple[str, ...]


TEMPLATES: dict[str, Template] = {t.id: t for t in (
    Template("pick_place", "seen", "pick up the {block} and place it on the {target}",
             ("block", "target")),
    Template("stack_all", "seen", "stack all the blocks", ()),
    Template("all_on_place", "seen", "put all the blocks on the {place}", ("place",)),
    Template("blocks_in_bowl", "seen", "put the blocks in the {bowl}", ("bowl",)),
    Template("matching_bowls", "seen", "put all the blocks in the bowls with matching colors", ()),
    Template("direction_of_bowl", "seen",
             "pick up the block to the {direction} of the {bowl} and place it on the {place}",
             ("direction", "bowl", "place")),
    Template("distance_to_bowl", "seen",
             "pick up the block {distance} to the {bowl} and place it on the {place}",
             ("distance", "bowl", "place")),
    Template("nth_from_direction", "seen",
             "pick up the {nth} block from the {direction} and place it on the {place}",
             ("nth", "direction", "place")),
    Template("different_corners", "unseen", "put all the blocks in different corners", ()),
    Template("mismatched_bowls", "unseen",
             "put the blocks in the bowls with mismatched colors", ()),
    Template("stack_on_place", "unseen", "stack all the blocks on the {place}", ("place",)),
    Template("offset_from_bowl", "unseen",
             "pick up the {block} and place it {magnitude} to the {direction} of the {bowl}",
             ("block", "magnitude", "direction", "bowl")),
    Template("corner_by_distance", "unseen",
             "pick up the {block} and place it in the corner {distance} to the {bowl}",
             ("block", "distance", "bowl")),
    Template("line", "unseen", "put all the blocks in a {line} line", ("line",)),
)}
SEEN_TEMPLATES = tuple(t for t in TEMPLATES if TEMPLATES[t].split == "seen")
UNSEEN_TEMPLATES = tuple(t for t in TEMPLATES if TEMPLATES[t].split == "unseen")
ALIASES = {**{f"SI{i + 1}": t for i, t in enumerate(SEEN_TEMPLATES)},
           **{f"UI{i + 1}": t for i, t in enumerate(UNSEEN_TEMPLATES)}}

# (blocks, bowls) ranges per template, inclusive
OBJECT_COUNTS = {
    "pick_place": ((2, 4), (1, 3)),
    "stack_all": ((2, 4), (0, 3)),
    "all_on_place": ((2, 4), (0, 3)),
    "blocks_in_bowl": ((2, 4), (1, 3)),
    "matching_bowls": ((2, 4), None),  # as many bowls as blocks, same colours
    "direction_of_bowl": ((2, 4), (1, 3)),
    "distance_to_bowl": ((2, 4), (1, 3)),
    "nth_from_direction": ((2, 4), (0, 2)),
    "different_corners": ((4, 4), (1, 3)),
    "mismatched_bowls": ((4, 4), None),
    "stack_on_place": ((2, 4), (1, 3)),
    "offset_from_bowl": ((1, 4), (1, 4)),
    "corner_by_distance": ((1, 4), (1, 3)),
    "line": ((3, 4), (0, 0)),
}


class TaskError(ValueError):
    """A task specification that names an unknown template or attribute."""


def template_id(name: str) -> str:
    """Canonical template id from an id or an alias (``SI1``..``SI8``, ``UI1``..``UI6``)."""
    name = ALIASES.get(name, name)
    if name not in TEMPLATES:
        raise TaskError(f"unknown template {name!r}; templates are {list(TEMPLATES)} "
                        f"(or {list(ALIASES)})")
    return name


def make_task(template: str, attributes: dict | None = None, seed: int = 0,
              split: str | None = None) -> dict:
    """A task instance: attributes, instruction, scene, referents, CaP query."""
    tid = template_id(template)
    tpl = TEMPLATES[tid]
    split = split or ("unseen" if tpl.split == "unseen" else "seen")
    if split not in SPLITS:
        raise TaskError(f"split must be one of {SPLITS}, got {split!r}")
    rng = np.random.default_rng([seed, sorted(TEMPLATES).index(tid)])
    attrs = _fill_attributes(tpl, dict(attributes or {}), split, rng)
    for _ in range(SCENE_TRIES):
        names = _choose_objects(tid, attrs, split, rng)
        try:
            positions = sample_positions(len(names), rng)
        except SceneError:
            continue
        xy = {n: np.array(pos) for n, pos in zip(names, positions)}
        referents = _resolve(tid, attrs, xy)
        if referents is None:
            continue
        task = {"template": tid, "split": split, "seed": seed, "attributes": attrs,
                "referents": referents}
        initial = {n: (*xy[n], 0.02 if n.endswith("block") else 0.0) for n in names}
        if check_success(task, initial):
            continue  # already done: not a test of anything
        order = list(rng.permutation(len(names)))
        listed = [names[i] for i in order]
        instruction = tpl.text.format(**attrs)
        task.update({
            "instruction": instruction,
            "objects": listed,
            "scene": [{"name": n, "position": [float(v) for v in xy[n]]} for n in listed],
            "query": f"objects = {listed}\n# {instruction}.",
        })
        return task
    raise TaskError(f"no feasible scene for {tid} with {attrs} (seed {seed})")


def task_from_spec(spec: dict) -> dict:
    """A task from the API form {template, attributes?, seed?, split?}; a full task (as
    ``make_task`` returns, with its scene) is taken as it is."""
    if not isinstance(spec, dict) or "template" not in spec:
        raise TaskError("task needs a 'template', e.g. {\"template\": \"line\", \"seed\": 0}")
    if "scene" in spec and "referents" in spec:
        return spec
    return make_task(spec["template"], spec.get("attributes"), int(spec.get("seed", 0) or 0),
                     spec.get("split"))


# ---- attributes and objects ------------------------------------------------------------------
def _fill_attributes(tpl: Template, attrs: dict, split: str, rng) -> dict:
    unknown = set(attrs) - set(tpl.slots)
    if unknown:
        raise TaskError(f"template {tpl.id} takes attributes {list(tpl.slots)}, "
                        f"not {sorted(unknown)}")
    colors = ATTRIBUTES["color"][split]
    out: dict[str, str] = {}
    for slot in tpl.slots:
        if slot in attrs:
            out[slot] = str(attrs[slot])
            continue
        if slot in ("block", "bowl"):
            used = {v.split(" ")[0] for k, v in out.items() if v.endswith(slot)}
            out[slot] = f"{rng.choice([c for c in colors if c not in used])} {slot}"
        elif slot == "target":
            kind = rng.choice(["block", "bowl"])
            used = {out["block"].split(" ")[0]} if kind == "block" else set()
            out[slot] = f"{rng.choice([c for c in colors if c not in used])} {kind}"
        else:
            out[slot] = str(rng.choice(ATTRIBUTES[slot][split]))
    _validate_attributes(tpl, out)
    return out


def _validate_attributes(tpl: Template, attrs: dict) -> None:
    for slot, value in attrs.items():
        if slot in ("block", "bowl", "target"):
            kinds = ("block", "bowl") if slot == "target" else (slot,)
            color, _, kind = value.partition(" ")
            if kind not in kinds or color not in ATTRIBUTES["color"]["seen"] + \
                    ATTRIBUTES["color"]["unseen"]:
                raise TaskError(f"attribute {slot} must be '<colour> {'/'.join(kinds)}', "
                                f"got {value!r}")
        else:
            allowed = ATTRIBUTES[slot]["seen"] + ATTRIBUTES[slot]["unseen"]
            if value not in allowed:
                raise TaskError(f"attribute {slot} must be one of {list(allowed)}, got {value!r}")
    if tpl.id == "pick_place" and attrs["block"] == attrs["target"]:
        raise TaskError("pick_place needs a target other than the block")
    if tpl.id == "nth_from_direction" and NTH_INDEX[attrs["nth"]] >= 4:
        raise TaskError("nth must be at most fourth")


def _choose_objects(tid: str, attrs: dict, split: str, rng) -> list[str]:
    palette = list(ATTRIBUTES["color"][split])
    named = [v for k, v in attrs.items() if k in ("block", "bowl", "target")]
    for v in named:  # an explicit attribute may use the other split's colour
        if v.split(" ")[0] not in palette:
            palette.append(v.split(" ")[0])
    (b_lo, b_hi), bowls_range = OBJECT_COUNTS[tid]
    if tid == "nth_from_direction":
        b_lo = max(b_lo, NTH_INDEX[attrs["nth"]] + 1)
    n_blocks = int(rng.integers(b_lo, b_hi + 1))
    blocks = [v for v in named if v.endswith("block")]
    bowls = [v for v in named if v.endswith("bowl")]
    if tid in ("matching_bowls", "mismatched_bowls"):
        colors = list(rng.choice(palette, size=n_blocks, replace=False))
        return [f"{c} block" for c in colors] + [f"{c} bowl" for c in colors]
    n_bowls = int(rng.integers(bowls_range[0], bowls_range[1] + 1))
    n_bowls = max(n_bowls, len(bowls))
    n_blocks = max(n_blocks, len(blocks))
    free = [c for c in palette if f"{c} block" not in blocks]
    blocks += [f"{c} block" for c in rng.choice(free, size=n_blocks - len(blocks), replace=False)]
    free = [c for c in palette if f"{c} bowl" not in bowls]
    bowls += [f"{c} bowl" for c in rng.choice(free, size=n_bowls - len(bowls), replace=False)]
    return blocks + bowls


# ---- referents (from the initial state) ------------------------------------------------------
def _blocks(xy: dict) -> list[str]:
    return [n for n in xy if n.endswith("block")]


def _resolve(tid: str, attrs: dict, xy: dict) -> dict | None:
    """The objects and places the instruction refers to, or None when the scene makes the
    instruction ambiguous or impossible."""
    blocks = _blocks(xy)
    if tid == "direction_of_bowl":
        axis = np.array(DIRECTION_VECTORS[attrs["direction"]])
        offsets = {b: float(np.dot(xy[b] - xy[attrs["bowl"]], axis)) for b in blocks}
        on_side = [b for b, d in offsets.items() if d > REFERENT_MARGIN_M]
        if len(on_side) != 1 or any(-REFERENT_MARGIN_M < d <= REFERENT_MARGIN_M
                                    for d in offsets.values()):
            return None
        return {"block": on_side[0], "place": attrs["place"]}
    if tid == "distance_to_bowl":
        dists = sorted((float(np.linalg.norm(xy[b] - xy[attrs["bowl"]])), b) for b in blocks)
        if len(dists) > 1 and dists[1][0] - dists[0][0] < REFERENT_MARGIN_M \
                or len(dists) > 1 and dists[-1][0] - dists[-2][0] < REFERENT_MARGIN_M:
            return None
        pick = dists[0] if attrs["distance"] == "closest" else dists[-1]
        return {"block": pick[1], "place": attrs["place"]}
    if tid == "nth_from_direction":
        axis = np.array(DIRECTION_VECTORS[attrs["direction"]])
        # "from the left" counts from the left edge: the most-left block first
        ranked = sorted(blocks, key=lambda b: -float(np.dot(xy[b], axis)))
        coords = [float(np.dot(xy[b], axis)) for b in ranked]
        if any(a - b < REFERENT_MARGIN_M for a, b in zip(coords, coords[1:])):
            return None
        k = NTH_INDEX[attrs["nth"]]
        if k >= len(ranked):
            return None
        return {"block": ranked[k], "place": attrs["place"]}
    if tid == "offset_from_bowl":
        bowl = xy[attrs["bowl"]]
        axis = np.array(DIRECTION_VECTORS[attrs["direction"]])
        need = 0.1 if attrs["magnitude"] == "a little" else MAGNITUDE_SPLIT_M + 0.05
        target = bowl + axis * need
        if not (REACH_X_M[0] <= target[0] <= REACH_X_M[1]
                and REACH_Y_M[0] <= target[1] <= REACH_Y_M[1]):
            return None
        return {"block": attrs["block"], "bowl": attrs["bowl"]}
    if tid == "corner_by_distance":
        bowl = xy[attrs["bowl"]]
        dists = sorted((float(np.linalg.norm(np.array(NAMED_PLACES[c]) - bowl)), c)
                       for c in CORNERS)
        if dists[1][0] - dists[0][0] < 0.02 or dists[-1][0] - dists[-2][0] < 0.02:
            return None
        corner = dists[0][1] if attrs["distance"] == "closest" else dists[-1][1]
        return {"block": attrs["block"], "corner": corner}
    if tid == "pick_place":
        return {"block": attrs["block"], "target": attrs["target"]}
    if tid in ("all_on_place", "stack_on_place"):
        return {"blocks": blocks, "place": attrs["place"]}
    if tid == "blocks_in_bowl":
        return {"blocks": blocks, "bowl": attrs["bowl"]}
    return {"blocks": blocks}


# ---- success checks --------------------------------------------------------------------------
def _xy_dist(a, b) -> float:
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))


def on_top_of(a_xyz, b_name: str, poses: dict) -> bool:
    """TABLETOP.md's on_top_of: xy distance below 0.06 m for places and bowls, below 0.04 m for
    blocks, and a higher than b."""
    if b_name in NAMED_PLACES:
        return _xy_dist(a_xyz, NAMED_PLACES[b_name]) < ON_PLACE_OR_BOWL_M
    b = poses[b_name]
    limit = ON_BLOCK_M if b_name.endswith("block") else ON_PLACE_OR_BOWL_M
    return _xy_dist(a_xyz, b) < limit and a_xyz[2] > b[2]


def check_success(task: dict, poses: dict) -> bool:
    """Whether the final ``poses`` ({name: [x, y, z]}) satisfy the task."""
    tid, attrs, ref = task["template"], task["attributes"], task["referents"]
    poses = {n: tuple(float(v) for v in (p["position"] if isinstance(p, dict) else p))
             for n, p in poses.items()}
    blocks = [n for n in poses if n.endswith("block")]
    bowls = [n for n in poses if n.endswith("bowl")]
    if tid == "pick_place":
        return on_top_of(poses[ref["block"]], ref["target"], poses)
    if tid == "stack_all":
        tower = sorted(blocks, key=lambda b: poses[b][2])
        return len(tower) > 1 and all(on_top_of(poses[up], down, poses)
                                      for down, up in zip(tower, tower[1:]))
    if tid == "all_on_place":
        return all(on_top_of(poses[b], ref["place"], poses) for b in blocks)
    if tid == "blocks_in_bowl":
        return all(on_top_of(poses[b], ref["bowl"], poses) for b in blocks)
    if tid == "matching_bowls":
        return all(on_top_of(poses[b], b.replace("block", "bowl"), poses) for b in blocks
                   if b.replace("block", "bowl") in poses)
    if tid in ("direction_of_bowl", "distance_to_bowl", "nth_from_direction"):
        return on_top_of(poses[ref["block"]], ref["place"], poses)
    if tid == "different_corners":
        corners = []
        for b in blocks:
            near = [c for c in CORNERS if _xy_dist(poses[b], NAMED_PLACES[c]) < NEAR_PLACE_M]
            if not near:
                return False
            corners.append(near[0])
        return len(set(corners)) == len(blocks)
    if tid == "mismatched_bowls":
        used = []
        for b in blocks:
            color = b.split(" ")[0]
            under = [w for w in bowls if not w.startswith(color + " ")
                     and on_top_of(poses[b], w, poses)]
            if not under:
                return False
            used.append(under[0])
        return len(set(used)) == len(blocks)
    if tid == "stack_on_place":
        place = NAMED_PLACES[ref["place"]]
        return all(_xy_dist(poses[b], place) < NEAR_PLACE_M for b in blocks)
    if tid == "offset_from_bowl":
        axis = np.array(DIRECTION_VECTORS[attrs["direction"]])
        block, bowl = poses[ref["block"]], poses[ref["bowl"]]
        along = float(np.dot(np.array(block[:2]) - np.array(bowl[:2]), axis))
        if along <= 0:
            return False
        return along < MAGNITUDE_SPLIT_M if attrs["magnitude"] == "a little" \
            else along >= MAGNITUDE_SPLIT_M
    if tid == "corner_by_distance":
        return _xy_dist(poses[ref["block"]], NAMED_PLACES[ref["corner"]]) < NEAR_PLACE_M
    if tid == "line":
        if any(poses[b][2] > ON_TABLE_Z_M for b in blocks):
            return False  # a stack is not a line
        pts = np.array([poses[b][:2] for b in blocks])
        if attrs["line"] == "horizontal":
            return float(np.ptp(pts[:, 1])) < LINE_SPREAD_M
        if attrs["line"] == "vertical":
            return float(np.ptp(pts[:, 0])) < LINE_SPREAD_M
        pts = pts[np.argsort(pts[:, 0])]
        d = pts[1:] - pts[0]
        if np.any(np.abs(np.abs(d[:, 0]) - np.abs(d[:, 1])) >= LINE_SPREAD_M):
            return False
        slopes = np.sign(d[:, 0] * d[:, 1])
        return bool(np.all(slopes == slopes[0]))  # one 45-degree line, not a V
    raise TaskError(f"no success check for {tid}")


def fill_program(program: str, task: dict) -> str:
    """A program template with ``$slot`` placeholders filled from a task's attributes."""
    return string.Template(program).substitute(task["attributes"])
