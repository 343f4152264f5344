"""Finite-time dynamic surface control as python-control blocks.

Liu, Wang and Zhang, "Robust Finite-Time Stability Control of a Class of
High-Order Uncertain Nonlinear Systems", Asian Journal of Control 17(1), 2015.
"""

from .filters import FirstOrderFilter, first_order_filter
from .ftdsc import ftdsc_controller
from .laws import ftdsc_law, gamma_from_bound, law_signal_names
from .loop import closed_loop, initial_state
from .model import StrictFeedbackModel, StrictFeedbackPlant, plant
from .powers import sig
from .references import (
    constant_reference,
    function_reference,
    reference_signal_names,
    sine_reference,
)
from .simulation import DEFAULTS, SimulationError, simulate

__version__ = "0.1.0"

__all__ = [
    "DEFAULTS",
    "FirstOrderFilter",
    "SimulationError",
    "StrictFeedbackModel",
    "StrictFeedbackPlant",
    "closed_loop",
    "constant_reference",
    "first_order_filter",
    "ftdsc_controller",
    "ftdsc_law",
    "function_reference",
    "gamma_from_bound",
    "initial_state",
    "law_signal_names",
    "plant",
    "reference_signal_names",
    "sig",
    "simulate",
    "sine_reference",
]
