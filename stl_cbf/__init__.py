"""stl_cbf: control barrier functions that guarantee a Signal Temporal Logic spec from one expert.

The method of Akella, Badithela, Murray and Ames, "Lipschitz Continuity of Signal Temporal Logic
Robustness Measures: Synthesizing Control Barrier Functions from One Expert Demonstration":

1. every STL formula has a robustness rho that is Lipschitz in the signal (Theorem 2);
2. around one expert signal s with rho(s, 0) > 0, h(x, t) = rho(s, 0)^2 - L^2 ||x - s(t)||_Q^2 is a
   time-varying CBF (Theorem 3, Eq. (barrier_function));
3. a QP safety filter keeps h >= 0, and so the spec.

This package is uploaded to the Robotarium (flattened into one file by ``rps_shim bundle``): it is
Python 3.10 code, and importing it loads neither cvxpy, clarabel nor matplotlib, and never rps.
"""

from __future__ import annotations

from stl_cbf.errors import (
    ActiveSetError,
    BackendUnavailableError,
    FilterError,
    FormulaDepthError,
    ScenarioError,
    SignalError,
    SpecificationError,
    STLCBFError,
    STLSyntaxError,
    TubeError,
)

# --- BEGIN stl (formulas, robustness, Lipschitz bookkeeping) ---
from stl_cbf.formulas import Always, And, Eventually, Formula, Interval, Not, Or, Until
from stl_cbf.lipschitz import LipschitzBound, norm_ratio
from stl_cbf.parse import parse
from stl_cbf.predicates import (
    BallDistance,
    BoxDistance,
    HalfspaceDistance,
    LinearPredicate,
    Predicate,
)
from stl_cbf.signal import Signal, signal_norm

# --- END stl ---

# --- BEGIN cbf (dynamics, input sets, expert tube, safety filter) ---
# isort: split
from stl_cbf.barriers import (
    Barrier,
    DiscBarrier,
    FunctionBarrier,
    HalfspaceBarrier,
    HighOrderBarrier,
    PairwiseDistanceBarrier,
    TubeBarrier,
)
from stl_cbf.dynamics import ControlAffine, DoubleIntegrator, SingleIntegrator, Unicycle
from stl_cbf.input_sets import BoxInputSet, InputSet, PolytopeInputSet, WheelSpeedLimit
from stl_cbf.multi_filter import ConstraintReport, SafetyFilter, SafetyResult
from stl_cbf.safety_filter import CBFFilter, FilterResult, FilterStatus
from stl_cbf.tube import DegenerateTubeWarning, ExpertTube

# --- END cbf ---

# --- BEGIN guarantee (discrete-time condition of the held step) ---
# isort: split
from stl_cbf.held_step import HeldStep, HeldStepCBF, HeldStepProjection, HeldStepSet, HeldStepStatus
from stl_cbf.trackability import TrackabilityBound, is_trackable, trackability_bound

# --- END guarantee ---

# --- BEGIN scenario (the tracking law; the Robotarium: construction, counts, report) ---
# isort: split
from stl_cbf.robotarium import (
    make_robotarium,
    robotarium_axes,
    robotarium_error_counts,
    robotarium_iterations,
    robotarium_report,
)
from stl_cbf.tracking import LyapunovTracker

# --- END scenario ---

__all__ = [
    "ActiveSetError",
    "Always",
    "And",
    "BackendUnavailableError",
    "BallDistance",
    "Barrier",
    "BoxDistance",
    "BoxInputSet",
    "CBFFilter",
    "ConstraintReport",
    "ControlAffine",
    "DegenerateTubeWarning",
    "DiscBarrier",
    "DoubleIntegrator",
    "Eventually",
    "ExpertTube",
    "FilterError",
    "FilterResult",
    "FilterStatus",
    "Formula",
    "FormulaDepthError",
    "FunctionBarrier",
    "HalfspaceBarrier",
    "HalfspaceDistance",
    "HeldStep",
    "HeldStepCBF",
    "HeldStepProjection",
    "HeldStepSet",
    "HeldStepStatus",
    "HighOrderBarrier",
    "InputSet",
    "Interval",
    "LinearPredicate",
    "LipschitzBound",
    "LyapunovTracker",
    "Not",
    "Or",
    "PairwiseDistanceBarrier",
    "PolytopeInputSet",
    "Predicate",
    "STLCBFError",
    "STLSyntaxError",
    "SafetyFilter",
    "SafetyResult",
    "ScenarioError",
    "Signal",
    "SignalError",
    "SingleIntegrator",
    "SpecificationError",
    "TrackabilityBound",
    "TubeBarrier",
    "TubeError",
    "Unicycle",
    "Until",
    "WheelSpeedLimit",
    "is_trackable",
    "make_robotarium",
    "norm_ratio",
    "parse",
    "robotarium_axes",
    "robotarium_error_counts",
    "robotarium_iterations",
    "robotarium_report",
    "signal_norm",
    "trackability_bound",
]

__version__ = "0.1.0"  # the distribution's version, the one place: pyproject.toml reads it
