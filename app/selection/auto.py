"""`strategy: "auto"`: the strategy and knobs a pool's accuracy calibration chose
(`exemplar calibrate`, app/evaluation/calibrate.py), kept in the pool's selection_params under
"auto".

A request that names no strategy gets "auto" when its pool is calibrated and Scheme 1 (the
paper's) otherwise; "auto" asked of a pool that was never calibrated is the pool's fixed prompt,
the one choice that cannot be worse than fixed. Knobs the request sets override the calibrated
ones.

>>> choice = {"strategy": "scheme1", "overrides": {"epsilon": 0.05, "delta": 0.3},
...           "why": "2.1x cheaper than fixed, -1.0 points (McNemar p 1.0)"}
>>> resolve_strategy(None, {"auto": choice}, {"delta": 0.5, "epsilon": None})[:2]
('scheme1', {'epsilon': 0.05, 'delta': 0.5})
>>> resolve_strategy("auto", {}, None)[0]
'fixed'
>>> resolve_strategy(None, {}, None)
('scheme1', {}, None)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

AUTO = "auto"
AUTO_KEY = "auto"  # in pools.selection_params
UNCALIBRATED_DEFAULT = "scheme1"
UNCALIBRATED_AUTO = "fixed"
NOT_CALIBRATED = ("the pool has no accuracy calibration (exemplar calibrate --pool ...), so auto "
                  "uses its fixed prompt, the one choice that cannot be worse than fixed")


def calibrated_choice(pool_params: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The calibration's choice stored on a pool, or None."""
    choice = (pool_params or {}).get(AUTO_KEY)
    return dict(choice) if isinstance(choice, Mapping) and choice.get("strategy") else None


def resolve_strategy(requested: str | None, pool_params: Mapping[str, Any] | None,
                     overrides: Mapping[str, Any] | None
                     ) -> tuple[str, dict[str, Any], str | None]:
    """(strategy to run, knobs, why) for a request's strategy (None: the default)."""
    request = {k: v for k, v in (overrides or {}).items() if v is not None}
    choice = calibrated_choice(pool_params)
    if requested is None:
        if choice is None:
            return UNCALIBRATED_DEFAULT, request, None
        requested = AUTO
    if requested != AUTO:
        return requested, request, None
    if choice is None:
        return UNCALIBRATED_AUTO, request, NOT_CALIBRATED
    knobs = dict(choice.get("overrides") or {})
    if "weights" in knobs and "weights" in request:
        request = {**request, "weights": {**knobs["weights"], **request["weights"]}}
    return str(choice["strategy"]), {**knobs, **request}, str(choice.get("why") or "calibrated")
