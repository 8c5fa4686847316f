"""jaxswim: a differentiable JAX simulator and design optimiser for magnetic microswimmers
that tow a cargo (Gutman & Or, Phys. Rev. E 93, 063105, 2016, and beyond).

Importing jaxswim switches JAX to float64; every entry point refuses to run in float32.

The public API is ``__all__``. Three groups in it are internals, kept at the top level for
tests, benchmarks and extensions and documented as such in the API reference: the model's
building blocks (``vector_field``, ``angle_rates``, ``assemble``, ``balance``, ``bodies``,
``rates``, ``dissipation``, ``elastic_power``, ``magnetic_power``), the status aliases of
:class:`RESULTS` (``CONVERGED``, ``INVALID``, ``NOT_CONVERGED``, ``STATUS_NAMES``), and the
paper's scripts (``table1``, ``eta_supremum``, ``table2``: ``jaxswim reproduce`` draws the
figures).
"""

from . import _config  # noqa: F401  (must come first: enables float64)
from . import _closed_form as closed_form
from ._chain import Chain as Chain
from ._drive import Waveform as Waveform
from ._hydro import Hydrodynamics as Hydrodynamics
from ._hydro import KINDS as HYDRODYNAMICS
from ._drive import ACTUATIONS as ACTUATIONS
from ._batch import nondimensional_metrics as nondimensional_metrics
from ._batch import steady_state_batch as steady_state_batch
from ._collocation import Collocation as Collocation
from ._collocation import collocation_steady_state as steady_state
from ._collocation import default_nodes as default_nodes
from ._collocation import periodic_orbit as periodic_orbit
from ._collocation import orbit_rates as orbit_rates
from ._collocation import orbit_floquet as orbit_floquet
from ._collocation import DenseSolve as DenseSolve
from ._collocation import FourierSolve as FourierSolve
from ._collocation import LinearSolver as LinearSolver
from ._config import enable_compilation_cache as enable_compilation_cache
from ._config import ensure_x64 as ensure_x64
from ._dynamics import angle_rates as angle_rates
from ._dynamics import assemble as assemble
from ._dynamics import balance as balance
from ._dynamics import bodies as bodies
from ._dynamics import dissipation as dissipation
from ._dynamics import elastic_power as elastic_power
from ._dynamics import magnetic_power as magnetic_power
from ._dynamics import rates as rates
from ._dynamics import vector_field as vector_field
from ._leading_order import LeadingOrder as LeadingOrder
from ._leading_order import leading_order as leading_order
from ._metrics import CONVERGED as CONVERGED
from ._metrics import INVALID as INVALID
from ._metrics import NOT_CONVERGED as NOT_CONVERGED
from ._metrics import RESULTS as RESULTS
from ._metrics import STATUS_NAMES as STATUS_NAMES
from ._metrics import SteadyState as SteadyState
from ._model import CASES as CASES
from ._model import Nondimensional as Nondimensional
from ._model import Scales as Scales
from ._model import Swimmer as Swimmer
from ._simulate import Trajectory as Trajectory
from ._simulate import shooting_steady_state as shooting_steady_state
from ._simulate import simulate as simulate
from ._simulate import attracting_steady_state as attracting_steady_state

from ._optimize import OptimizeResult as OptimizeResult
from ._problem import DesignResult as DesignResult
from ._optimize import optimize as optimize
from ._optimize import Problem as Problem
from ._profiles import ProfileResult as ProfileResult
from ._waveforms import WaveformResult as WaveformResult
from ._waveforms import optimize_waveform as optimize_waveform
from ._profiles import optimize_profiles as optimize_profiles
from ._profiles import PROFILES as PROFILES
from ._optimize import table1 as table1
from ._optimize import eta_supremum as eta_supremum
from ._gradients import METHODS as GRADIENT_METHODS
from ._gradients import metric_gradients as metric_gradients
from ._units import PhysicalSwimmer as PhysicalSwimmer
from ._units import physical_swimmer as physical_swimmer
from ._presets import PRESETS as PRESETS
from ._predict import Prediction as Prediction
from ._presets import Preset as Preset
from ._presets import load_swimmer_file as load_swimmer_file
from ._predict import predict as predict
from ._presets import preset as preset
from ._predict import table2 as table2
from ._design import Family as Family
from ._design import ConicalFilament as ConicalFilament
from ._design import Filament as Filament
from ._design import HelixFamily as HelixFamily
from ._design import PaperCase as PaperCase
from ._helix import Helix as Helix
from ._helix import HelixState as HelixState
from ._helix import RotatingField as RotatingField
from ._helix import StepOut as StepOut
from ._helix import helix_resistance as helix_resistance
from ._helix import helix_simulate as helix_simulate
from ._helix import helix_steady_state as helix_steady_state
from ._helix import helix_step_out as helix_step_out
from ._helix import helix_reduced as helix_reduced
from ._helix import ReducedHelix as ReducedHelix
from ._chain3d import planar_orbit_stability_3d as stability_in_space
from ._chain3d import simulate3d as simulate_in_space
from ._chain3d import TWIST_RATIO as TWIST_RATIO
from ._chain_space import ChainSpaceState as ChainSpaceState
from ._chain_space import steady_state_in_space as steady_state_in_space
from ._chain_space import SpaceMean as SpaceMean
from ._chain_space import mean_in_space as mean_in_space
from ._space_drive import SpaceDrive as SpaceDrive
from ._space_drive import SpaceOrbit as SpaceOrbit
from ._space_drive import SpaceDriveResult as SpaceDriveResult
from ._space_drive import periodic_orbit_in_space as periodic_orbit_in_space
from ._wall_space import WallDrift as WallDrift
from ._wall_space import wall_drift_in_space as wall_drift_in_space
from ._wall_reaction import WallReaction as WallReaction
from ._wall_reaction import wall_reaction as wall_reaction
from ._space_drive import optimize_drive_in_space as optimize_drive_in_space
from ._helix_design import HelixDesignResult as HelixDesignResult
from ._helix_design import optimize_helix as optimize_helix
from ._space_design import SpaceDesignResult as SpaceDesignResult
from ._space_design import optimize_in_space as optimize_in_space
from ._wall import wall_self_mobility as wall_self_mobility
from ._fit import FitData as FitData
from ._fit import FitResult as FitResult
from ._fit import MODEL_PARAMS as FIT_PARAMETERS
from ._fit import fit as fit
from ._fit import fit_data as fit_data
from ._fit import load_fit_data as load_fit_data
from ._fit import model_speeds as model_speeds

import importlib.metadata as _metadata

try:
    __version__ = _metadata.version("jaxswim")
except _metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0.1.0+unknown"

__all__ = [
    "__version__",
    "closed_form",
    "Chain",
    "Waveform",
    "Hydrodynamics",
    "HYDRODYNAMICS",
    "ACTUATIONS",
    "nondimensional_metrics",
    "steady_state_batch",
    "Collocation",
    "steady_state",
    "default_nodes",
    "periodic_orbit",
    "orbit_rates",
    "orbit_floquet",
    "DenseSolve",
    "FourierSolve",
    "LinearSolver",
    "enable_compilation_cache",
    "ensure_x64",
    "angle_rates",
    "assemble",
    "balance",
    "bodies",
    "dissipation",
    "elastic_power",
    "magnetic_power",
    "rates",
    "vector_field",
    "LeadingOrder",
    "leading_order",
    "CONVERGED",
    "INVALID",
    "NOT_CONVERGED",
    "RESULTS",
    "STATUS_NAMES",
    "SteadyState",
    "CASES",
    "Nondimensional",
    "Scales",
    "Swimmer",
    "Trajectory",
    "shooting_steady_state",
    "simulate",
    "attracting_steady_state",
    "DesignResult",
    "OptimizeResult",
    "optimize",
    "Problem",
    "ProfileResult",
    "WaveformResult",
    "optimize_waveform",
    "optimize_profiles",
    "PROFILES",
    "table1",
    "eta_supremum",
    "GRADIENT_METHODS",
    "metric_gradients",
    "PhysicalSwimmer",
    "physical_swimmer",
    "PRESETS",
    "Prediction",
    "Preset",
    "load_swimmer_file",
    "predict",
    "preset",
    "table2",
    "Family",
    "Filament",
    "ConicalFilament",
    "HelixFamily",
    "PaperCase",
    "Helix",
    "HelixState",
    "RotatingField",
    "StepOut",
    "helix_resistance",
    "helix_simulate",
    "helix_steady_state",
    "helix_step_out",
    "helix_reduced",
    "ReducedHelix",
    "stability_in_space",
    "simulate_in_space",
    "steady_state_in_space",
    "SpaceMean",
    "mean_in_space",
    "SpaceDrive",
    "SpaceOrbit",
    "SpaceDriveResult",
    "periodic_orbit_in_space",
    "WallDrift",
    "wall_drift_in_space",
    "WallReaction",
    "wall_reaction",
    "optimize_drive_in_space",
    "ChainSpaceState",
    "TWIST_RATIO",
    "HelixDesignResult",
    "optimize_helix",
    "SpaceDesignResult",
    "optimize_in_space",
    "wall_self_mobility",
    "FitData",
    "FitResult",
    "FIT_PARAMETERS",
    "fit",
    "fit_data",
    "load_fit_data",
    "model_speeds",
]
