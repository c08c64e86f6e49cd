"""Response metrics of one run and the structural-control benchmark criteria.

A run of the master (any strategy, or the uncontrolled structure; any number of floors N and
of dampers D) becomes a :class:`Response`: plain numpy arrays on the run's time grid, SI
units. From it

* :func:`summary` gives what a structural engineer reads first: peak and RMS absolute floor
  acceleration per floor (the paper's Fig. 5), peak and RMS inter-story drift per story, peak
  and RMS floor displacement and velocity, peak and RMS base shear, and per damper its peak and
  RMS force, peak stroke, velocity and power;
* :func:`benchmark_criteria` gives the dimensionless evaluation criteria J1-J6 and J11-J14 of
  the benchmark control problems, a controlled run against the uncontrolled one.

Definitions
-----------
The criteria are those of Ohtori, Christenson, Spencer & Dyke (2004), "Benchmark control
problems for seismically excited nonlinear buildings", J. Eng. Mech. 130(4), 366-385
(doi:10.1061/(ASCE)0733-9399(2004)130:4(366)), in the form in which later benchmark studies
reproduce them. Where the paper was looked for (the stored copies of its preprint found at
pdfslide.net/documents/benchmark-control-problems.html and of the extended report at
nees.org/resources/2403) only its opening pages could be read, not the section that defines the
criteria; so the formulas below are not checked against the printed page. docs/metrics.md
says what each one takes and what is left out. Two simplifications relative to the
benchmark: one earthquake record per call (the benchmark takes the maximum of each criterion
over its four records; do that outside, e.g. ``max(J1 over records)``), and the criteria of a
linear building only (below).

Notation: ``d_i(t)`` inter-story drift of story i, ``h_i`` its height, ``xa_i''(t)`` absolute
acceleration of floor i, ``m_i`` its mass, ``x_i(t)``, ``x_i'(t)`` floor displacement and
velocity relative to the ground; device l (l = 1..D, a damper in story j_l): ``f_l(t)`` its
force, ``y_l(t)``, ``y_l'(t)`` its stroke and velocity (the drift and drift velocity of story
j_l), ``P_l(t) = f_l(t) y_l'(t)`` its power. Superscript ``u`` marks the uncontrolled run.
Peaks are over the whole record and over floors/stories/devices; ``||y||`` is the *normed*
(RMS) value over the run duration ``t_f = t[-1] - t[0]``::

    ||y|| = sqrt( (1/t_f) * integral_{t[0]}^{t[-1]} y(t)^2 dt )        (trapezoid rule)

Base shear ``F_b(t) = sum_i m_i xa_i''(t)`` (the sum of the floor inertia forces, which equals
the total force the frame *and* the dampers transmit to the ground). Seismic weight
``W = g sum_i m_i``.

====  ============================================================================================
J1    peak drift ratio  ``max_{t,i} |d_i|/h_i  /  max_{t,i} |d_i^u|/h_i``
J2    peak floor acceleration  ``max_{t,i} |xa_i''|  /  max_{t,i} |xa_i''^u|``
J3    peak base shear  ``max_t |F_b|  /  max_t |F_b^u|``
J4    normed drift ratio  ``max_i ||d_i||/h_i  /  max_i ||d_i^u||/h_i``
J5    normed floor acceleration  ``max_i ||xa_i''||  /  max_i ||xa_i''^u||``
J6    normed base shear  ``||F_b||  /  ||F_b^u||``
J11   peak control force  ``max_{t,l} |f_l| / W``
J12   peak device stroke  ``max_{t,l} |y_l| / x_max``,  ``x_max = max_{t,i} |x_i^u|``
J13   peak control power  ``max_t |sum_l P_l| / (xdot_max W)``,  ``xdot_max = max_{t,i} |x_i'^u|``
J14   normed control power  ``||sum_l P_l|| / (xdot_max W)``
====  ============================================================================================

J1-J6 < 1 mean the controlled run responds less than the uncontrolled one. J11-J14 measure the
control effort, with the maximum over the devices for the force and the stroke and the sum over
the devices for the power; with one damper they are that damper's. The damper's force is taken
as the structure receives it (for the Spencer plant, after the load cell is zeroed at the
preloaded equilibrium, DESIGN.md section 7).

What is left out, and what stands in:

* **J7-J10** (peak and normed ductility, dissipated energy, plastic connections) measure
  yielding of the members of the benchmark's nonlinear frame: curvatures at the member ends and
  their plastic rotations. A linear building of floor degrees of freedom has neither members nor
  yielding (J9 would be 0/0), so they are not computed.
* **J13/J14, power.** The benchmark's ``P_l`` is the power the device *requires*; for a
  semi-active damper that is the electrical power of its coil, which no model here has (the
  MR damper models take a voltage, not a coil current). ``P_l = f_l y_l'`` is used instead: the
  mechanical power the damper takes from the structure, the power an active device of the same
  force would have to supply, so an upper bound of the effort. J14 is the normed value of the
  total power, ``||sum_l P_l||``; some reproductions write it as the time average
  ``(1/t_f) integral sum_l P_l dt`` instead, which for a dissipative device is smaller.
* **J15-J17** (number of devices, of sensors, computational resources) are counts, not
  responses: the number of devices is ``Response.n_dampers``; sensors and controller states
  depend on the strategy and are not counted.

With ``story_heights_m = None`` (equal heights) the heights cancel in J1 and J4, which are then
computed from the drifts in metres.

Why the trapezoid rule: it is exact for piecewise-linear histories, second order on smooth ones
(error ``<= t_f h^2 max|(y^2)''| / 12`` on a uniform step h), and on a uniform grid over whole
periods it integrates ``sin^2`` exactly (discrete orthogonality), so a sinusoid's normed value
is ``A / sqrt(2)`` to rounding. The RMS values of :func:`summary` are the same normed values,
so they agree with J4-J6.

These functions are post-processing, called once per run: plain numpy, no per-step cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scenarios.ground_motions import STANDARD_GRAVITY_M_PER_S2

__all__ = [
    "Response",
    "damper_story",
    "damper_instances_in",
    "normed_value",
    "base_shear_N",
    "seismic_weight_N",
    "summary",
    "benchmark_criteria",
    "CRITERIA",
]

CRITERIA = ("J1", "J2", "J3", "J4", "J5", "J6", "J11", "J12", "J13", "J14")
"""Keys of :func:`benchmark_criteria`, in order (J11-J14 only for a run with a damper)."""

_FLOOR_FIELDS = ("abs_accel_m_per_s2", "drift_m", "displacement_m", "velocity_m_per_s")
_DAMPER_FIELDS = ("damper_force_N", "damper_velocity_m_per_s", "damper_stroke_m")

_TIME_SPAN_REL_TOL = 1e-9
"""Relative tolerance on the equality of the controlled and uncontrolled run spans.

The normed criteria J4-J6 compare RMS values over t_f; two runs of the same record on the same
grid have spans equal to rounding (k h on an integer counter), while a different record length
differs by at least one step, i.e. by far more than 1e-9 of the span.
"""

_MASS_REL_TOL = 1e-12
"""Relative tolerance on the equality of the two runs' floor masses (same structure: same
numbers, up to a few ulps if they went through a file or an FMU start value)."""


# ---------------------------------------------------------------------------------------------
# Damper instances of a result
# ---------------------------------------------------------------------------------------------


def damper_story(instance: str, single_story: int = 1) -> int:
    """The story of a damper instance, from its name (ISSUE23 naming): ``damper_{j}`` is the
    damper in story j; ``damper`` is the only damper of its system, in ``single_story``.

    Parameters
    ----------
    instance : str
        ``"damper"`` or ``"damper_{j}"`` (j >= 1).
    single_story : int
        The story of the one damper named ``damper`` (the scenario's ``[damper] stories[0]``).

    Returns
    -------
    int
        The story j (floor j-1 to floor j).
    """
    if instance == "damper":
        return int(single_story)
    head, _, tail = instance.rpartition("_")
    if head == "damper" and tail.isdigit() and int(tail) >= 1:
        return int(tail)
    raise ValueError(f"damper instance {instance!r}: must be 'damper' or 'damper_<story>' (story >= 1)")


def damper_instances_in(columns, instances=("damper",), single_story: int = 1) -> list:
    """The damper instances of a result: those of ``instances`` whose force column
    ``<instance>.force`` is among ``columns``, with their stories, in the order given.

    Parameters
    ----------
    columns : iterable of str
        The result's column names (``instance.variable``).
    instances : sequence of str
        The system's damper instance names: ``("damper",)`` for one damper,
        ``("damper_1", "damper_3")`` for dampers in stories 1 and 3.
    single_story : int
        The story of an instance named ``damper`` (:func:`damper_story`).

    Returns
    -------
    list of (str, int)
        ``(instance, story)`` of each damper recorded.
    """
    have = set(columns)
    return [(name, damper_story(name, single_story)) for name in instances if f"{name}.force" in have]


# ---------------------------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------------------------


def _as_float_array(name, value):
    try:
        arr = np.array(value, dtype=float)  # a copy: the Response must not alias the caller's
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be an array of numbers, "
                         f"got {type(value).__name__}") from None
    return arr


def _check_all_finite(name, arr):
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where_txt = "[" + ", ".join(map(str, idx)) + "]"
        raise ValueError(f"{name}{where_txt} = {float(arr[idx])!r}: must be finite "
                         f"({int(bad.sum())} non-finite value(s) in {name})")


def _check_positive_tuple(name, value, n, unit):
    arr = _as_float_array(name, value)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} has shape {arr.shape}: must hold one value per floor, ({n},)")
    for i, v in enumerate(arr):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name}[{i}] = {float(v)!r} {unit}: must be finite and > 0")
    return tuple(float(v) for v in arr)


def _readonly(arr):
    arr.setflags(write=False)
    return arr


# ---------------------------------------------------------------------------------------------
# The response of one run
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Response:
    """The response of one run on its time grid (SI units), checked when built.

    All arrays are copied to read-only float64 arrays. ``eq=False``: two responses compare by
    identity (an element-wise ``==`` of arrays has no single truth value).

    Attributes
    ----------
    time_s : (T,) array [s]
        Strictly increasing, finite, T >= 2 (the master's ``t_k = k h``).
    abs_accel_m_per_s2 : (T, N) array [m/s^2]
        Absolute floor accelerations ``xa_i'' = x_i'' + xg''`` (DESIGN.md section 2).
    drift_m : (T, N) array [m]
        Inter-story drifts ``d_1 = x_1``, ``d_i = x_i - x_{i-1}`` (see
        :meth:`from_floor_histories`, which computes them).
    displacement_m : (T, N) array [m]
        Floor displacements relative to the ground.
    velocity_m_per_s : (T, N) array [m/s]
        Floor velocities relative to the ground.
    damper_force_N : (T,) or (T, D) array [N] or None
        Damper force as the structure receives it, one column per damper (a (T,) array is one
        damper); None for the uncontrolled structure.
    damper_velocity_m_per_s : (T,) or (T, D) array [m/s] or None
        Piston velocity: the drift velocity of the damper's story (for the damper in story 1,
        the floor-1 velocity).
    damper_stroke_m : (T,) or (T, D) array [m] or None
        Piston displacement: the drift of the damper's story (story 1: floor-1 displacement).
    masses_kg : tuple of N floats [kg]
        Floor masses, each finite and > 0.
    story_heights_m : tuple of N floats [m] or None
        Story heights for the drift ratios of J1/J4; None = equal heights (they cancel).
    damper_names : tuple of D str or None
        A name per damper column (the instance names, e.g. ``("damper_1", "damper_3")``);
        None: ``("damper",)`` for one damper, ``("damper 1", ..., "damper D")`` for several.

    The three damper fields are all arrays of the same shape or all None.

    Raises
    ------
    ValueError
        naming the field, for a wrong shape, a non-finite value, a non-increasing time, a
        non-positive mass or height, or damper fields only partly given.
    """

    time_s: np.ndarray
    abs_accel_m_per_s2: np.ndarray
    drift_m: np.ndarray
    displacement_m: np.ndarray
    velocity_m_per_s: np.ndarray
    damper_force_N: np.ndarray | None
    damper_velocity_m_per_s: np.ndarray | None
    damper_stroke_m: np.ndarray | None
    masses_kg: tuple
    story_heights_m: tuple | None = None
    damper_names: tuple | None = None

    def __post_init__(self):
        set_ = object.__setattr__  # frozen dataclass: the checked copies replace the inputs

        t = _as_float_array("time_s", self.time_s)
        if t.ndim != 1 or t.shape[0] < 2:
            raise ValueError(f"time_s has shape {t.shape}: must be 1-D with at least 2 samples")
        _check_all_finite("time_s", t)
        steps = np.diff(t)
        if not (steps > 0.0).all():
            k = int(np.argmax(~(steps > 0.0)))
            raise ValueError(f"time_s[{k + 1}] = {float(t[k + 1])!r} s after time_s[{k}] = "
                             f"{float(t[k])!r} s: "
                             "must be strictly increasing")
        set_(self, "time_s", _readonly(t))
        n_t = t.shape[0]

        n_floors = None
        for name in _FLOOR_FIELDS:
            arr = _as_float_array(name, getattr(self, name))
            if arr.ndim != 2 or arr.shape[0] != n_t or arr.shape[1] < 1:
                want = f"({n_t}, N)" if n_floors is None else f"({n_t}, {n_floors})"
                raise ValueError(f"{name} has shape {arr.shape}: must be (T, N) = {want}, "
                                 "one row per time_s sample, one column per floor")
            if n_floors is None:
                n_floors = arr.shape[1]
            elif arr.shape[1] != n_floors:
                raise ValueError(f"{name} has shape {arr.shape}: must be (T, N) = "
                                 f"({n_t}, {n_floors}), the same N as {_FLOOR_FIELDS[0]}")
            _check_all_finite(name, arr)
            set_(self, name, _readonly(arr))

        given = [getattr(self, name) is not None for name in _DAMPER_FIELDS]
        if any(given) and not all(given):
            missing = [n for n, g in zip(_DAMPER_FIELDS, given) if not g]
            present = [n for n, g in zip(_DAMPER_FIELDS, given) if g]
            raise ValueError(f"{', '.join(missing)} = None while {', '.join(present)} given: "
                             "the damper fields must be all arrays (a run with a damper) or all "
                             "None (the uncontrolled structure)")
        if all(given):
            shape = None
            for name in _DAMPER_FIELDS:
                arr = _as_float_array(name, getattr(self, name))
                if shape is None:
                    if arr.ndim not in (1, 2) or arr.shape[0] != n_t or arr.ndim == 2 and arr.shape[1] < 1:
                        raise ValueError(f"{name} has shape {arr.shape}: must be (T,) = ({n_t},), one value "
                                         "per time_s sample, or (T, D), one column per damper")
                    shape = arr.shape
                elif arr.shape != shape:
                    raise ValueError(f"{name} has shape {arr.shape}: must be {shape}, the shape of "
                                     f"{_DAMPER_FIELDS[0]}")
                _check_all_finite(name, arr)
                set_(self, name, _readonly(arr))
            n_d = 1 if len(shape) == 1 else shape[1]
            names = self.damper_names
            if names is None:
                names = ("damper",) if n_d == 1 else tuple(f"damper {k}" for k in range(1, n_d + 1))
            names = tuple(str(v) for v in names) if not isinstance(names, str) else (names,)
            if len(names) != n_d or len(set(names)) != n_d:
                raise ValueError(f"damper_names = {names!r}: must be {n_d} distinct names, one per damper "
                                 "column")
            set_(self, "damper_names", names)
        elif self.damper_names is not None:
            raise ValueError(f"damper_names = {self.damper_names!r} without damper histories: must be None")

        set_(self, "masses_kg", _check_positive_tuple("masses_kg", self.masses_kg, n_floors, "kg"))
        if self.story_heights_m is not None:
            set_(self, "story_heights_m",
                 _check_positive_tuple("story_heights_m", self.story_heights_m, n_floors, "m"))

    @property
    def n_floors(self) -> int:
        """Number of floors (= stories) N."""
        return self.abs_accel_m_per_s2.shape[1]

    @property
    def duration_s(self) -> float:
        """Run duration t_f = t[-1] - t[0] [s], the span of the normed values."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def has_damper(self) -> bool:
        """True when the run carries damper histories (all three damper fields)."""
        return self.damper_force_N is not None

    @property
    def n_dampers(self) -> int:
        """Number of dampers D (0 without damper histories)."""
        return 0 if self.damper_names is None else len(self.damper_names)

    def damper_columns(self, name: str) -> np.ndarray:
        """A damper field as a (T, D) array, one column per damper (a read-only view).

        Parameters
        ----------
        name : str
            ``"damper_force_N"``, ``"damper_velocity_m_per_s"`` or ``"damper_stroke_m"``.

        Returns
        -------
        ndarray, shape (T, D)
        """
        if name not in _DAMPER_FIELDS:
            raise ValueError(f"name = {name!r}: must be one of {', '.join(_DAMPER_FIELDS)}")
        arr = getattr(self, name)
        if arr is None:
            raise ValueError(f"{name}: this run has no damper histories")
        return arr[:, None] if arr.ndim == 1 else arr

    def damper_power_W(self) -> np.ndarray:
        """Power of each damper ``P_l = f_l x_d,l'`` [W], shape (T, D) (the mechanical power the
        device takes from the structure; the module docstring says why this stands for the
        benchmark's "power required by the device").

        Returns
        -------
        ndarray, shape (T, D)
        """
        return self.damper_columns("damper_force_N") * self.damper_columns("damper_velocity_m_per_s")

    @classmethod
    def from_floor_histories(cls, time_s, displacement_m, velocity_m_per_s, abs_accel_m_per_s2,
                             masses_kg, damper_force_N=None, damper_velocity_m_per_s=None,
                             damper_stroke_m=None, story_heights_m=None, damper_names=None) -> "Response":
        """Build a Response from floor histories, computing the inter-story drifts.

        ``d_1 = x_1`` (the first story spans ground to floor 1, x relative to the ground) and
        ``d_i = x_i - x_{i-1}`` for i >= 2.

        Parameters
        ----------
        time_s, displacement_m, velocity_m_per_s, abs_accel_m_per_s2, masses_kg
            As the attributes of :class:`Response` of the same names.
        damper_force_N, damper_velocity_m_per_s, damper_stroke_m, story_heights_m, damper_names
            As the attributes of the same names; all three damper arrays or none.

        Returns
        -------
        Response
        """
        x = _as_float_array("displacement_m", displacement_m)
        if x.ndim != 2:
            raise ValueError(f"displacement_m has shape {x.shape}: must be (T, N)")
        drift = np.diff(x, axis=1, prepend=0.0)
        return cls(time_s=time_s, abs_accel_m_per_s2=abs_accel_m_per_s2, drift_m=drift,
                   displacement_m=x, velocity_m_per_s=velocity_m_per_s,
                   damper_force_N=damper_force_N, damper_velocity_m_per_s=damper_velocity_m_per_s,
                   damper_stroke_m=damper_stroke_m, masses_kg=masses_kg,
                   story_heights_m=story_heights_m, damper_names=damper_names)


# ---------------------------------------------------------------------------------------------
# Elementary quantities
# ---------------------------------------------------------------------------------------------


def normed_value(time_s, values) -> np.ndarray | float:
    """Normed (RMS) value ``sqrt((1/t_f) integral y^2 dt)`` along axis 0, trapezoid rule.

    ``t_f = time_s[-1] - time_s[0]``. For ``values`` of shape (T,) returns a float, for (T, N)
    an (N,) array. The grid may be non-uniform. Discretisation error of the integral on a
    uniform step h: at most ``t_f h^2 max|(y^2)''| / 12``; zero for piecewise-linear ``y^2`` and
    for ``sin^2`` over whole periods (see the module docstring).

    Parameters
    ----------
    time_s : array_like, shape (T,)
        Times [s].
    values : array_like, shape (T, ...)
        The signal(s).

    Returns
    -------
    ndarray or float
        The normed value per column.
    """
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"time_s has shape {t.shape}: must be 1-D with at least 2 samples")
    if y.shape[:1] != t.shape:
        raise ValueError(f"values has shape {y.shape}: its first axis must match time_s {t.shape}")
    t_f = float(t[-1] - t[0])
    if not (math.isfinite(t_f) and t_f > 0.0):
        raise ValueError(f"time_s spans {t_f!r} s: must be finite and > 0")
    mean_square = np.trapezoid(y * y, t, axis=0) / t_f
    out = np.sqrt(mean_square)
    return float(out) if out.ndim == 0 else out


def base_shear_N(r: Response) -> np.ndarray:
    """Base shear history ``F_b(t) = sum_i m_i xa_i''(t)`` [N], shape (T,).

    Parameters
    ----------
    r : Response
        One run.

    Returns
    -------
    ndarray, shape (T,)
    """
    return r.abs_accel_m_per_s2 @ np.asarray(r.masses_kg)


def seismic_weight_N(r: Response) -> float:
    """Seismic weight ``W = g sum_i m_i`` [N], g = standard gravity 9.80665 m/s^2.

    Parameters
    ----------
    r : Response
        One run.

    Returns
    -------
    float
    """
    return STANDARD_GRAVITY_M_PER_S2 * math.fsum(r.masses_kg)


def _drift_ratio(r: Response) -> np.ndarray:
    if r.story_heights_m is None:
        return r.drift_m
    return r.drift_m / np.asarray(r.story_heights_m)


def _peak(a) -> float:
    return float(np.max(np.abs(a)))


def _floats(a) -> list:
    return [float(v) for v in a]


# ---------------------------------------------------------------------------------------------
# Summary of one run
# ---------------------------------------------------------------------------------------------


def summary(r: Response) -> dict:
    """What an engineer reads first about one run; plain floats and lists (JSON-ready).

    Keys (per-floor / per-story entries are lists of N floats, floor 1 first; RMS = the normed
    value of the module docstring, trapezoid rule over ``duration_s``):

    ``n_floors``, ``duration_s``;
    ``peak_abs_accel_m_per_s2``, ``rms_abs_accel_m_per_s2`` (per floor, the paper's Fig. 5);
    ``peak_drift_m``, ``rms_drift_m`` (per story);
    ``peak_drift_ratio`` (per story, ``max_t |d_i| / h_i``; None without story heights);
    ``peak_displacement_m``, ``rms_displacement_m``, ``peak_velocity_m_per_s``,
    ``rms_velocity_m_per_s`` (per floor, relative to the ground);
    ``peak_base_shear_N``, ``rms_base_shear_N``, ``seismic_weight_N``;
    the damper entries, None for a run without a damper: ``peak_damper_force_N``,
    ``rms_damper_force_N``, ``peak_damper_stroke_m``, ``peak_damper_velocity_m_per_s`` (the
    largest over the dampers: with one damper, its own), ``peak_damper_power_W`` (``max_t
    |sum_l P_l|``) and ``rms_damper_power_W`` (``||sum_l P_l||``), the total power of the
    dampers as J13 and J14 take it, and ``dampers``: per damper name (``Response.damper_names``)
    a dict of ``peak_force_N``, ``rms_force_N``, ``peak_stroke_m``, ``peak_velocity_m_per_s``,
    ``peak_power_W``, ``rms_power_W``.

    Parameters
    ----------
    r : Response
        One run.

    Returns
    -------
    dict
        Peak and RMS accelerations per floor, peak drift and force, and what else is known.
    """
    return summary_of_parts([summary_parts(r)])


#: Per damper: summary key -> (damper field or "power", "peak" or "rms").
_PER_DAMPER = {"peak_force_N": ("damper_force_N", "peak"), "rms_force_N": ("damper_force_N", "rms"),
               "peak_stroke_m": ("damper_stroke_m", "peak"),
               "peak_velocity_m_per_s": ("damper_velocity_m_per_s", "peak"),
               "peak_power_W": ("power", "peak"), "rms_power_W": ("power", "rms")}
#: The scalar damper keys of the summary -> the per-damper key they are the largest of (None: of the total power).
_DAMPER_SCALARS = {"peak_damper_force_N": "peak_force_N", "rms_damper_force_N": "rms_force_N",
                   "peak_damper_stroke_m": "peak_stroke_m",
                   "peak_damper_velocity_m_per_s": "peak_velocity_m_per_s",
                   "peak_damper_power_W": None, "rms_damper_power_W": None}


def summary_parts(r: Response) -> dict:
    """The parts :func:`summary` is made of, for one piece of a run: peaks and the trapezoid
    integrals of the squares, which :func:`summary_of_parts` combines over consecutive pieces.

    Pieces of one run that share their boundary samples (each piece starts with the last
    sample of the one before) give the summary of the whole run: the peaks are the largest of
    the pieces', the integrals their sums. So a run of any length is summarised a chunk at a
    time, and one piece gives :func:`summary` itself, bit for bit.

    Parameters
    ----------
    r : Response
        One piece of a run (>= 2 samples).

    Returns
    -------
    dict
        ``peaks``, ``integrals`` (name -> ndarray or float), ``t0``, ``t1``, ``n_floors``,
        ``seismic_weight_N``, ``has_damper``, ``has_heights``, ``damper_names``.
    """
    t = r.time_s
    shear = base_shear_N(r)

    def integral(y):
        return np.trapezoid(y * y, t, axis=0)

    peaks = {
        "peak_abs_accel_m_per_s2": np.max(np.abs(r.abs_accel_m_per_s2), axis=0),
        "peak_drift_m": np.max(np.abs(r.drift_m), axis=0),
        "peak_displacement_m": np.max(np.abs(r.displacement_m), axis=0),
        "peak_velocity_m_per_s": np.max(np.abs(r.velocity_m_per_s), axis=0),
        "peak_base_shear_N": np.max(np.abs(shear)),
    }
    integrals = {
        "rms_abs_accel_m_per_s2": integral(r.abs_accel_m_per_s2),
        "rms_drift_m": integral(r.drift_m),
        "rms_displacement_m": integral(r.displacement_m),
        "rms_velocity_m_per_s": integral(r.velocity_m_per_s),
        "rms_base_shear_N": integral(shear),
    }
    if r.story_heights_m is not None:
        peaks["peak_drift_ratio"] = np.max(np.abs(_drift_ratio(r)), axis=0)
    if r.has_damper:
        power = r.damper_power_W()
        total = power.sum(axis=1)
        for key, (field, kind) in _PER_DAMPER.items():
            y = power if field == "power" else r.damper_columns(field)
            if kind == "peak":
                peaks["damper." + key] = np.max(np.abs(y), axis=0)
            else:
                integrals["damper." + key] = integral(y)
        peaks["peak_damper_power_W"] = np.max(np.abs(total))
        integrals["rms_damper_power_W"] = integral(total)
    return {"peaks": peaks, "integrals": integrals, "t0": float(t[0]), "t1": float(t[-1]),
            "n_floors": r.n_floors, "seismic_weight_N": seismic_weight_N(r), "has_damper": r.has_damper,
            "has_heights": r.story_heights_m is not None, "damper_names": r.damper_names}


def summary_of_parts(parts) -> dict:
    """The :func:`summary` of a run from the :func:`summary_parts` of its consecutive pieces.

    Parameters
    ----------
    parts : sequence of dict
        :func:`summary_parts` of the pieces, in time order (at least one).

    Returns
    -------
    dict
        As :func:`summary`.
    """
    parts = list(parts)
    first = parts[0]
    t_f = parts[-1]["t1"] - first["t0"]
    if not (math.isfinite(t_f) and t_f > 0.0):
        raise ValueError(f"time_s spans {t_f!r} s: must be finite and > 0")

    def peak(name):
        values = [p["peaks"][name] for p in parts]
        return values[0] if len(values) == 1 else np.max(np.stack(values), axis=0)

    def rms(name):
        total = parts[0]["integrals"][name]
        for p in parts[1:]:
            total = total + p["integrals"][name]
        return np.sqrt(total / t_f)

    def per_floor(v):
        return _floats(v)

    out = {
        "n_floors": first["n_floors"],
        "duration_s": t_f,
        "peak_abs_accel_m_per_s2": per_floor(peak("peak_abs_accel_m_per_s2")),
        "rms_abs_accel_m_per_s2": per_floor(rms("rms_abs_accel_m_per_s2")),
        "peak_drift_m": per_floor(peak("peak_drift_m")),
        "rms_drift_m": per_floor(rms("rms_drift_m")),
        "peak_drift_ratio": per_floor(peak("peak_drift_ratio")) if first["has_heights"] else None,
        "peak_displacement_m": per_floor(peak("peak_displacement_m")),
        "rms_displacement_m": per_floor(rms("rms_displacement_m")),
        "peak_velocity_m_per_s": per_floor(peak("peak_velocity_m_per_s")),
        "rms_velocity_m_per_s": per_floor(rms("rms_velocity_m_per_s")),
        "peak_base_shear_N": float(peak("peak_base_shear_N")),
        "rms_base_shear_N": float(rms("rms_base_shear_N")),
        "seismic_weight_N": first["seismic_weight_N"],
    }
    if first["has_damper"]:
        per_damper = {key: _floats(peak("damper." + key) if kind == "peak" else rms("damper." + key))
                      for key, (_, kind) in _PER_DAMPER.items()}
        for key, source in _DAMPER_SCALARS.items():
            if source is None:
                out[key] = float(peak(key) if key.startswith("peak") else rms(key))
            else:
                out[key] = max(per_damper[source])
        out["dampers"] = {name: {key: values[k] for key, values in per_damper.items()}
                          for k, name in enumerate(first["damper_names"])}
    else:
        out.update(dict.fromkeys(_DAMPER_SCALARS))
        out["dampers"] = None
    return out


# ---------------------------------------------------------------------------------------------
# Benchmark criteria
# ---------------------------------------------------------------------------------------------


def _ratio(name, num, den, what):
    if not den > 0.0:
        raise ValueError(f"{name}: the uncontrolled {what} is {den!r}: must be > 0 to normalise "
                         "(is the uncontrolled run excited at all?)")
    return float(num / den)


def _check_comparable(c: Response, u: Response):
    if c.n_floors != u.n_floors:
        raise ValueError(f"controlled has {c.n_floors} floors but uncontrolled has {u.n_floors}: "
                         "the criteria compare the same structure")
    for i, (mc, mu) in enumerate(zip(c.masses_kg, u.masses_kg)):
        if not math.isclose(mc, mu, rel_tol=_MASS_REL_TOL):
            raise ValueError(f"masses_kg[{i}] = {mc!r} kg (controlled) but {mu!r} kg "
                             "(uncontrolled): the criteria compare the same structure")
    if c.story_heights_m != u.story_heights_m:
        raise ValueError(f"story_heights_m = {c.story_heights_m!r} (controlled) but "
                         f"{u.story_heights_m!r} (uncontrolled): must be the same")
    span = max(c.duration_s, u.duration_s)
    for label, a, b in (("start", c.time_s[0], u.time_s[0]), ("end", c.time_s[-1], u.time_s[-1])):
        if abs(a - b) > _TIME_SPAN_REL_TOL * span:
            raise ValueError(f"time_s {label}s at {float(a)!r} s (controlled) but {float(b)!r} s "
                             "(uncontrolled): the normed criteria J4-J6 need the same span t_f")


def benchmark_criteria(controlled: Response, uncontrolled: Response) -> dict[str, float]:
    """Evaluation criteria J1-J6 and J11-J14 of a controlled run (module docstring).

    Parameters
    ----------
    controlled : Response
        The run to evaluate. J11-J14 are returned only when it has damper histories (any
        number of dampers: J11 and J12 take the largest over the devices, J13 and J14 the sum
        of their powers).
    uncontrolled : Response
        The uncontrolled structure under the same ground motion: same floors, masses, story
        heights and time span (its damper fields, if any, are ignored).

    Returns
    -------
    dict
        ``{"J1": ..., ..., "J6": ..., "J11": ..., ..., "J14": ...}``, plain floats, dimensionless.

    Raises
    ------
    ValueError
        when the two runs are not of the same structure and span, when an uncontrolled
        normaliser (peak, normed value, x_max, xdot_max) is zero, naming it.
    """
    c, u = controlled, uncontrolled
    _check_comparable(c, u)

    dr_c, dr_u = _drift_ratio(c), _drift_ratio(u)
    fb_c, fb_u = base_shear_N(c), base_shear_N(u)
    tc, tu = c.time_s, u.time_s

    out = {
        "J1": _ratio("J1", _peak(dr_c), _peak(dr_u), "peak drift ratio"),
        "J2": _ratio("J2", _peak(c.abs_accel_m_per_s2), _peak(u.abs_accel_m_per_s2),
                     "peak floor acceleration"),
        "J3": _ratio("J3", _peak(fb_c), _peak(fb_u), "peak base shear"),
        "J4": _ratio("J4", float(np.max(normed_value(tc, dr_c))),
                     float(np.max(normed_value(tu, dr_u))), "normed drift ratio"),
        "J5": _ratio("J5", float(np.max(normed_value(tc, c.abs_accel_m_per_s2))),
                     float(np.max(normed_value(tu, u.abs_accel_m_per_s2))),
                     "normed floor acceleration"),
        "J6": _ratio("J6", normed_value(tc, fb_c), normed_value(tu, fb_u), "normed base shear"),
    }
    if c.has_damper:
        weight = seismic_weight_N(c)
        x_max = _peak(u.displacement_m)
        xdot_max = _peak(u.velocity_m_per_s)
        power = c.damper_power_W().sum(axis=1)  # sum over the devices, then over time
        out["J11"] = float(_peak(c.damper_force_N) / weight)  # max over time and devices
        out["J12"] = _ratio("J12", _peak(c.damper_stroke_m), x_max,
                            "peak floor displacement x_max")
        out["J13"] = _ratio("J13", _peak(power) / weight, xdot_max,
                            "peak floor velocity xdot_max")
        out["J14"] = _ratio("J14", normed_value(tc, power) / weight, xdot_max,
                            "peak floor velocity xdot_max")
    return out
