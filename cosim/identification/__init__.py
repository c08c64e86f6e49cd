"""Identify an MR damper from measured data (``mr-cosim identify``; docs/identify.md).

A laboratory record (piston displacement, optionally velocity, command voltage and force, a few
kHz) is read from a CSV file with a column map, and the parameters of one of the project's two
damper models (``fmus/damper/mr_damper_models.py``: the modified LuGre model of the paper or the
Spencer et al. (1997) modified Bouc-Wen model) are fitted to it by
:func:`scipy.optimize.least_squares`, simulating the very physics of MRDamper.fmu at the
record's own sample steps (:func:`simulate`), plus a constant force offset (a load cell's zero
is not the model's). The fit window is ``t < T`` (default: the first 70 % of the record); the
rest is held out and scored. For LuGre the paper's own route is run too: the controller's
adaptive identification (observer + normalised gradient law, eqs 4-6, MRControllerLaw) offline
over the fit window, and where its estimates end is reported.

Physics-first: this module reads and checks data, simulates, fits and writes files; it imports
nothing of the co-simulation master. Bad input raises :class:`IdentifyError` with a one-line
message naming the file and the line or column; nothing is written before every check passed.

The simulation (:func:`simulate`): at each sample ``k`` the force at the damper's state of
``t_k`` for the inputs of sample ``k`` (the LuGre force has direct feedthrough of the voltage,
the Bouc-Wen force acts through its voltage filter), then the damper's step over
``t_k+1 - t_k`` with the inputs held: MRDamper at a communication step of that length. Uneven
timestamps are therefore simulated at each sample's own step, not resampled. The C port of the
damper (``cosim/csrc/mrc_loop.c``, ``mrc_damper_series``) runs it when a C compiler is found
(the same bits as the Python classes, tests/studies/test_identify.py); else the Python classes do, about
35-40 times slower (measured by benchmarks/bench_identify.py).
"""

__all__ = [
    "IdentifyError",
    "SIGNALS",
    "UNITS",
    "MODELS",
    "DEFAULT_TRAIN_FRACTION",
    "VELOCITY_WINDOW_S",
    "VELOCITY_POLYORDER",
    "MIN_SAMPLES_PER_PARAMETER",
    "ColumnSpec",
    "Record",
    "parse_column_map",
    "read_record",
    "velocity_from_displacement",
    "simulate",
    "nrmse",
    "fitted_parameter_names",
    "fit_damper",
    "adaptive_identification",
    "identify",
    "write_outputs",
    "damper_toml",
    "controller_toml",
    "synthetic_record",
    "write_csv",
]

from .record import (  # noqa: F401
    ColumnSpec,
    DEFAULT_TRAIN_FRACTION,
    IdentifyError,
    MIN_SAMPLES_PER_PARAMETER,
    MODELS,
    Record,
    SIGNALS,
    UNITS,
    parse_column_map,
    read_record,
)
from .velocity import VELOCITY_POLYORDER, VELOCITY_WINDOW_S, velocity_from_displacement  # noqa: F401
from .simulation import nrmse, simulate  # noqa: F401
from .fit import adaptive_identification, fit_damper, fitted_parameter_names  # noqa: F401
from .pipeline import identify  # noqa: F401
from .outputs import controller_toml, damper_toml, write_outputs  # noqa: F401
from .synthetic import synthetic_record, write_csv  # noqa: F401
