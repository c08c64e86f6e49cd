"""Ground-acceleration inputs for the co-simulation master.

Two kinds of input drive the structure (DESIGN.md sections 3 and 6, the paper's section 4):

* recorded earthquakes, read from files: the PEER NGA ``.AT2`` format (:func:`read_at2`) and a
  plain two-column ``time, acceleration`` CSV (:func:`read_csv`); the El Centro 1940 NS record
  ships with the package in two digitisations (:func:`elcentro`);
* random inputs: band-limited Gaussian white noise (:func:`band_limited_white_noise`, the
  paper's "stationary band-limited white noise") and the Kanai-Tajimi filtered white noise
  (:func:`kanai_tajimi`).

Every input becomes a :class:`GroundMotion`: a uniformly sampled acceleration history in m/s^2
starting at t = 0. Files in units of g are converted once, when read, with
:data:`STANDARD_GRAVITY_M_PER_S2`. The master samples a motion on its communication grid with
:meth:`GroundMotion.on_grid` (linear interpolation between the record's samples, zero after the
record ends); the default benchmark uses El Centro compressed five times in time
(``elcentro().scaled(time_scale=0.2)``, DESIGN.md section 3).

Malformed files raise :class:`GroundMotionError` (a ``ValueError``) whose message reads
``"<file>:<line>: <what was wrong>; expected <what>"``. Bad arguments raise ``ValueError`` naming
the parameter, its value and the rule.
"""

__all__ = [
    "record_csv_text",
    "STANDARD_GRAVITY_M_PER_S2",
    "UNIT_FACTORS_TO_M_PER_S2",
    "CSV_TIME_STEP_REL_TOL",
    "GroundMotionError",
    "GroundMotionFileNotFoundError",
    "GroundMotion",
    "read_at2",
    "read_csv",
    "elcentro",
    "band_limited_white_noise",
    "band_pass_kernel",
    "next_fast_length",
    "kanai_tajimi",
    "kanai_tajimi_state_space",
    "kanai_tajimi_discrete_model",
    "check_number",
]

from .checks import (  # noqa: F401
    CSV_TIME_STEP_REL_TOL,
    GroundMotionError,
    GroundMotionFileNotFoundError,
    STANDARD_GRAVITY_M_PER_S2,
    UNIT_FACTORS_TO_M_PER_S2,
    check_number,
)
from .motion import GroundMotion  # noqa: F401
from .readers import read_at2, read_csv, record_csv_text  # noqa: F401
from .records import RECORDS, elcentro, record  # noqa: F401
from .white_noise import band_limited_white_noise, band_pass_kernel, next_fast_length  # noqa: F401
from .kanai_tajimi import kanai_tajimi, kanai_tajimi_discrete_model, kanai_tajimi_state_space  # noqa: F401
