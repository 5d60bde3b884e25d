"""The coupled ALT finite-element drill-string model (numpy/scipy/numba, no ROS).

The room: the physics of the string and its surroundings, one module per physical part (mesh,
element, mass, damping, banded, environment, sealoads, contact, bitrock, compensator, topdrive,
system, statics, integrator, newton), the stepping API (docs/architecture.md "Model stepping
API": simulator.py with its public types in types.py, the kernels' parameters in
parameters.py, the input path in input_path.py over the reconstruction of inputs.py, the
compiled period loop in stepping.py, the outputs and validity warnings in outputs.py, the 3-D
profile in profile.py) and the optional numba compilation (_jit.py).

What it may import: numpy, scipy, numba and the standard library; nothing of drillstring_sim
outside model/, neither the configuration package (a configuration is passed in, its sections
read by attribute), nor ROS, the bag code or any layer above. The public names are imported
from here: ``from drillstring_sim.model import Simulator, StepInputs, ...``.
"""

from .simulator import Simulator
from .statics import StaticSolveError
from .types import INPUT_FIELDS, ModelInfo, SolverError, StepInputs, StepOutputs

__all__ = [
    "INPUT_FIELDS",
    "ModelInfo",
    "Simulator",
    "SolverError",
    "StaticSolveError",
    "StepInputs",
    "StepOutputs",
]
