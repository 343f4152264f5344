"""Finite-time dynamic surface control as python-control blocks.

Liu, Wang and Zhang, "Robust Finite-Time Stability Control of a Class of
High-Order Uncertain Nonlinear Systems", Asian Journal of Control 17(1), 2015.
"""

from . import analysis, paper, plants, studies, teaching
from ._cbackend import c_cache_dir, clear_c_cache
from ._runs import StudyExit, StudyInterrupted
from ._solve import FallbackWarning, TimedOut
from .actuators import (
    ActuatorBlock,
    InputDelay,
    actuator_lag,
    dead_zone,
    input_delay,
    measurement_noise,
    quantizer,
    rate_limit,
    saturation,
)
from .adaptive import adaptive_dsc_controller, center_grid
from .analysis import (
    epsilon_from_gamma,
    filter_condition,
    lemma1_settling_time,
    measured_surface_settling,
    surface_energy,
    surface_settling_bound,
    theorem1_neighbourhood,
    ultimate_surface_bound,
)
from .backstepping import BacksteppingLaw, backstepping_controller, derive_backstepping
from .batch import BatchResult, simulate_batch
from .blocks import DeclaredSystem, LibraryBlock, declared_system
from .cfb import cfb_controller
from .dsc import dsc_controller, dsc_law
from .engine import DiagramError
from .explore import Explorer, explore
from .explosion import (
    FAMILIES,
    block_ops,
    explosion_of_terms,
    plot_explosion,
    surface_law_size,
)
from .export import ExportError, export_c
from .filterbench import FilterBench, filter_bench
from .filters import (
    CommandFilter,
    FirstOrderFilter,
    LevantDifferentiator,
    command_filter,
    first_order_filter,
    levant_differentiator,
)
from .ftdsc import ftdsc_controller, ftdsc_law, gamma_from_bound
from .fts import EQ50_BETA, fts_controller, fts_exponents
from .linearization import LinearizationError, linearize, operating_point
from .loop import Loop, LoopRoles, closed_loop, initial_state
from .metrics import settling_time, signal, tracking_metrics
from .model import ModelTerm, StrictFeedbackModel, StrictFeedbackPlant, plant
from .options import DEFAULTS, reset_defaults
from .oscillation import Oscillation, oscillation_metrics, steady_oscillation
from .plants import (
    PLANTS,
    Benchmark,
    dc_motor,
    flexible_joint,
    inverted_pendulum,
    moore_greitzer,
    ship_course,
)
from .plotting import (
    plot_comparison,
    plot_robustness_map,
    plot_signals,
    plot_sweep,
    signal_label,
)
from .powers import sig
from .ppc import ppc_controller, ppc_rho0
from .references import (
    constant_reference,
    function_reference,
    reference_signal_names,
    sine_reference,
)
from .registry import CONTROLLERS, ControllerSpec
from .response import LoopResponse
from .sampling import SampledController, sampled
from .sampling_study import SamplingStudy, max_sampling_period
from .simulation import SimulationError, simulate
from .studies import Example, grid, monte_carlo, random_uncertainty, sweep
from .study import Study, study
from .surface import law_signal_names

__version__ = "0.1.0"

__all__ = [  # sorted; tests/test_docs.py checks it and that every name has its API page
    "actuator_lag",
    "ActuatorBlock",
    "adaptive_dsc_controller",
    "analysis",
    "backstepping_controller",
    "BacksteppingLaw",
    "BatchResult",
    "Benchmark",
    "block_ops",
    "c_cache_dir",
    "center_grid",
    "cfb_controller",
    "clear_c_cache",
    "closed_loop",
    "command_filter",
    "CommandFilter",
    "constant_reference",
    "CONTROLLERS",
    "ControllerSpec",
    "dc_motor",
    "dead_zone",
    "declared_system",
    "DeclaredSystem",
    "DEFAULTS",
    "derive_backstepping",
    "DiagramError",
    "dsc_controller",
    "dsc_law",
    "epsilon_from_gamma",
    "EQ50_BETA",
    "Example",
    "explore",
    "Explorer",
    "explosion_of_terms",
    "export_c",
    "ExportError",
    "FallbackWarning",
    "FAMILIES",
    "filter_bench",
    "filter_condition",
    "FilterBench",
    "first_order_filter",
    "FirstOrderFilter",
    "flexible_joint",
    "ftdsc_controller",
    "ftdsc_law",
    "fts_controller",
    "fts_exponents",
    "function_reference",
    "gamma_from_bound",
    "grid",
    "initial_state",
    "input_delay",
    "InputDelay",
    "inverted_pendulum",
    "law_signal_names",
    "lemma1_settling_time",
    "levant_differentiator",
    "LevantDifferentiator",
    "LibraryBlock",
    "LinearizationError",
    "linearize",
    "Loop",
    "LoopResponse",
    "LoopRoles",
    "max_sampling_period",
    "measured_surface_settling",
    "measurement_noise",
    "ModelTerm",
    "monte_carlo",
    "moore_greitzer",
    "operating_point",
    "Oscillation",
    "oscillation_metrics",
    "paper",
    "plant",
    "plants",
    "PLANTS",
    "plot_comparison",
    "plot_explosion",
    "plot_robustness_map",
    "plot_signals",
    "plot_sweep",
    "ppc_controller",
    "ppc_rho0",
    "quantizer",
    "random_uncertainty",
    "rate_limit",
    "reference_signal_names",
    "reset_defaults",
    "sampled",
    "SampledController",
    "SamplingStudy",
    "saturation",
    "settling_time",
    "ship_course",
    "sig",
    "signal",
    "signal_label",
    "simulate",
    "simulate_batch",
    "SimulationError",
    "sine_reference",
    "steady_oscillation",
    "StrictFeedbackModel",
    "StrictFeedbackPlant",
    "studies",
    "Study",
    "study",
    "StudyExit",
    "StudyInterrupted",
    "surface_energy",
    "surface_law_size",
    "surface_settling_bound",
    "sweep",
    "teaching",
    "theorem1_neighbourhood",
    "TimedOut",
    "tracking_metrics",
    "ultimate_surface_bound",
]


def __getattr__(name):
    if name == "nlsys":  # the old name looked like control.nlsys, which it is not
        raise AttributeError(
            "fb.nlsys was renamed fb.declared_system: it is control.nlsys with a declaration "
            "of which inputs the outputs read (feedthrough=)"
        )
    raise AttributeError(f"module 'ftdsc_blocks' has no attribute {name!r}")
