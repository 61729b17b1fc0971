"""stability: certify networked manipulators under delayed sliding-mode control, with evidence."""

import os as _os

# The work is many small dense eigenproblems and SDPs: multithreaded OpenBLAS makes them ~10x
# slower on a loaded 2-core machine (measured in benchmarks/spectral.py). A default only: a value
# the user set wins, and it has no effect once NumPy was imported before this package.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from stability.closed_loop import (
    DelaySystem,
    NetworkLoop,
    SlidingSubsystem,
    network_loop,
    protocol_coefficients,
    sliding_subsystem,
)
from stability.config import Config, default_config_text, load_config, parse_config
from stability.exceptions import ComputationError, ConfigError, DimensionError, StabilityError
from stability.metrics import Metrics, compute_metrics
from stability.model import ManipulatorModel, derive_model
from stability.network import laplacian, modal_systems
from stability.simulate import SimulationResult, simulate_batch

__all__ = [
    "ComputationError",
    "Config",
    "ConfigError",
    "DelaySystem",
    "DimensionError",
    "ManipulatorModel",
    "Metrics",
    "NetworkLoop",
    "SimulationResult",
    "SlidingSubsystem",
    "StabilityError",
    "compute_metrics",
    "default_config_text",
    "derive_model",
    "laplacian",
    "load_config",
    "modal_systems",
    "network_loop",
    "parse_config",
    "protocol_coefficients",
    "simulate_batch",
    "sliding_subsystem",
]

__version__ = "0.1.0"

# `simulate` and `certify` are modules of this package and functions inside them; the functions are not
# re-exported here so that `import stability.simulate as sim` keeps naming the module.
