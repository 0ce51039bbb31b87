"""eelsim: dynamic modelling and simulation of 3-D hybrid eel-like robots.

Implements Gallot, Ibrahim & Khalil, "Dynamic Modeling and simulation of a 3-D Hybrid structure
Eel-Like Robot": a free-floating head followed by parallel modules in series, solved by an O(n)
recursive Newton–Euler algorithm with a free base and a Morison strip model of the fluid
(docs/model.md).

Layers, lowest first; a module imports only from its own layer and those below
(tests/test_architecture.py checks it):

0. ``errors``, ``core``        spatial algebra, rotations, input checks; ``gym_registration``, the
                               Gymnasium id registered without importing Gymnasium
1. ``mechanism``, ``fluid``    the parallel modules' legs and actuation; the fluid models
2. ``robot``                   bodies, the model, the paper's preset, gaits, the gait's workspace check
3. ``dynamics``                the reference kinematics, the three passes and the forward dynamics
4. ``control``                 controllers (PD, computed torque, CPG, heading), actuator limits
5. ``sim``                     the head state, run options, results, the reference integrators
6. ``fast``                    the compiled copy of 3 and 5
7. ``api``                     one name per algorithm, with the backend switch
8. ``analysis``                energy books, swim metrics, studies
9. ``io``, ``config``          file formats (results, checkpoints, atomic writes); the config schema
                               and its builders
10. ``viz``, ``export``, ``sweep``  figures, animation and the HTML viewer; Pinocchio, MJCF and URDF models;
                               gait sweeps and optimisation
11. ``runs``, ``envs``         the ``eelsim simulate`` run: run folders, chunked and resumed runs, studies;
                               the Gymnasium environment (its frames drawn by ``viz``)
12. ``cli``                    the command line
"""

from __future__ import annotations

from .analysis.energy import energy_budget
from .analysis.metrics import swim_summary
from .api import (
    check_gait,
    forward_dynamics,
    head_acceleration,
    inverse_dynamics,
    mass_matrix,
    simulate,
    simulate_batch,
)
from .dynamics.results import ForwardDynamicsResult, InverseDynamicsResult
from .errors import (
    ConfigError,
    EelsimError,
    EelsimWarning,
    FolderBusyError,
    SimulationDivergedError,
    SingularityError,
    WorkspaceError,
)
from .fluid import FLUID_MODELS, FluidModel, FluidTerms, Kirchhoff, Lighthill, Morison
from .gym_registration import register_lazily as _register_gym
from .mechanism import ModuleGeometry, module_geometries
from .robot.bodies import Ballast
from .robot.gait import FunctionGait, GaitSum, JointMotion, SampledGait, TravellingWave
from .robot.manoeuvres import AsymmetricWave, GaitSequence, JointOffset
from .robot.model import EelModel, build_model
from .robot.paper import paper_model
from .sim.results import BatchResult, SimulationResult
from .version import __version__

_register_gym()  # gymnasium.make("eelsim/EelSwim-v1") once Gymnasium is imported: no import here

__all__ = [
    "__version__", "AsymmetricWave", "Ballast", "BatchResult", "build_model", "check_gait",
    "ConfigError", "EelModel", "EelsimError", "EelsimWarning", "FolderBusyError",
    "energy_budget", "FLUID_MODELS", "forward_dynamics", "ForwardDynamicsResult", "FluidModel", "FluidTerms",
    "FunctionGait", "GaitSum", "head_acceleration",
    "inverse_dynamics", "InverseDynamicsResult", "JointMotion", "JointOffset", "Kirchhoff", "Lighthill",
    "mass_matrix", "ModuleGeometry",
    "module_geometries", "Morison", "paper_model", "SampledGait", "GaitSequence", "simulate", "simulate_batch",
    "SimulationDivergedError", "SimulationResult", "SingularityError", "swim_summary", "TravellingWave",
    "WorkspaceError",
]
