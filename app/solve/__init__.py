"""POST /v1/solve: select -> prompt -> LLM -> run -> retry with the error. See solver.py."""

from __future__ import annotations

from app.solve.schemas import SolveIn, SolveOut
from app.solve.solver import Solved, check_request, solve

__all__ = ["SolveIn", "SolveOut", "Solved", "check_request", "solve"]
