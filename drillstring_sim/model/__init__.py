"""The coupled ALT finite-element drill-string model (numpy/scipy/numba, no ROS)."""

from .simulator import (
    INPUT_FIELDS,
    ModelInfo,
    Simulator,
    SolverError,
    StepInputs,
    StepOutputs,
)
from .statics import StaticSolveError

__all__ = [
    "INPUT_FIELDS",
    "ModelInfo",
    "Simulator",
    "SolverError",
    "StaticSolveError",
    "StepInputs",
    "StepOutputs",
]
