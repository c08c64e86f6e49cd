"""MRController FMU: wiring only; the control laws are ``mr_controller_laws``.

A sampled digital controller (DESIGN.md section 4): in ``fmi2DoStep(t_k, h)`` it samples its
inputs at ``t_k`` and computes the voltage it outputs for ``[t_k, t_k+1)``; no output has direct
feedthrough. The number of stories (length of ``absolute_acceleration[i]`` and of the nominal
structure) is fixed when the FMU is built.
"""

import dataclasses
import functools
import math
import operator

from pythonfmu import Fmi2Slave

from fmus import fmu_support as fmi
from fmus.controller import mr_controller_laws as law
from fmus.structure import shear_frame_models as sfm


DAMPER_NAMES = ("sigma_a", "sigma_0", "a0", "sigma_2", "sigma_b")
DAMPER_UNITS = ("N/m", "N/(m.V)", "1/m", "N.s/m", "N.s/(m.V)")


def theta_text(n_stories: int) -> tuple:
    """Text, unit and adaptation-gain unit of each theta_S entry ``(K_j1..K_jN, C_j1..C_jN, M_jj)``
    of the damper's story j (README section 6).

    Parameters
    ----------
    n_stories : int
        N.

    Returns
    -------
    tuple
        ``(texts, units, gain_units)``, 2N + 1 strings each.
    """
    n = int(n_stories)
    texts = ([f"K[j,{k}], stiffness-matrix entry of row j = damper_story, column {k}" for k in range(1, n + 1)]
             + [f"C[j,{k}], damping-matrix entry of row j = damper_story, column {k}" for k in range(1, n + 1)]
             + ["M[j,j], the mass of floor j = damper_story"])
    return (tuple(texts), ("N/m",) * n + ("N.s/m",) * n + ("kg",),
            ("N/m3",) * n + ("N.s2/m3",) * n + ("kg.s2/m2",))

# Scalar parameters: (FMU name, ControllerConfig field, unit, description)
SCALARS = (
    ("passive_voltage", "passive_voltage_V", "V", "Voltage of the passive strategy (>= 0; clipped to v_max)"),
    ("v_max", "v_max_V", "V", "Saturation voltage of the damper driver (> 0)"),
    ("reference.zeta", "zeta", "1", "Damping ratio of the reference model x1'' + 2 zeta w x1' + w^2 x1 = -xg'' (> 0)"),
    ("reference.omega", "omega_rad_per_s", "rad/s", "Natural frequency w of the reference model (> 0)"),
    ("reference.kappa", "kappa_N_s_per_m", "N.s/m", "Feedback gain kappa on the reference error xi (> 0)"),
    ("identification.lambda1", "lambda1", "1/s", "Eq 6 forgetting factor lambda1 (>= 0; 0 with lambda2 = 0: constant Gamma)"),
    ("identification.lambda2", "lambda2", "1", "Eq 6 factor lambda2 (0 <= lambda2 < 2)"),
    ("identification.mu", "mu", "N2", "Normalisation constant mu of N = sqrt(mu + psi.psi) (> 0)"),
    ("identification.L", "observer_gain_L", "m/(N.s)", "Observer gain L of eq 4 (0 <= L <= 1/sigma_1)"),
    ("identification.sigma_1", "sigma_1_N_s_per_m", "N.s/m", "sigma_1 of the LuGre model: fixed and known (> 0)"),
    ("inverse.delta", "delta", "N/V", "Regularisation delta of the inverse controller's division (> 0)"),
    ("lqg.accel_weight", "lqg_accel_weight_s4_per_m2", "s4/m2", "Clipped-optimal: weight on each absolute floor acceleration"),
    ("lqg.force_weight", "lqg_force_weight_per_N2", "1/N2", "Clipped-optimal: weight on the control force (> 0)"),
    ("lqg.ground_accel_intensity", "lqg_ground_accel_intensity_m2_per_s3", "m2/s3",
     "Clipped-optimal: intensity of the white ground acceleration (Kalman process noise, > 0)"),
    ("lqg.accel_noise_intensity", "lqg_accel_noise_intensity_m2_per_s3", "m2/s3",
     "Clipped-optimal: intensity of each accelerometer's noise (> 0)"),
    ("lqg.disp_noise_intensity", "lqg_disp_noise_intensity_m2_s", "m2.s",
     "Clipped-optimal: intensity of the displacement sensor's noise (> 0)"),
    ("range.displacement", "max_abs_displacement_m", "m", "Sensor range: measured displacements are saturated to +-this"),
    ("range.velocity", "max_abs_velocity_m_per_s", "m/s", "Sensor range: measured velocities are saturated to +-this"),
    ("range.acceleration", "max_abs_accel_m_per_s2", "m/s2", "Sensor range: measured accelerations are saturated to +-this"),
    ("range.force", "max_abs_force_N", "N", "Sensor range: the measured force is saturated to +-this"),
    # robust modifications of the gradient law (fmus/controller/README.md section 4.6); each off at its default.
    # Their variables come last in the table (APPENDED_SCALARS), so that no earlier value reference moved.
    ("identification.dead_zone", "dead_zone_N", "N",
     "Dead zone d0 on the prediction error driving eq 5: eps - d0 above d0, eps + d0 below -d0, else 0 "
     "(>= 0; 0 = off)"),
    ("identification.leakage", "leakage_per_s", "1/s",
     "Leakage sigma of eq 5 toward the initial estimates: -h sigma (theta - theta_0) per step "
     "(>= 0; 0 = off; h sigma < 1)"),
    ("identification.gain_margin", "gain_margin", "1",
     "Caps the per-step normalised gain h psi.Gamma psi / N^2 of eq 5 at 2 gain_margin, a fraction of its "
     "stability limit 2 (0 < gain_margin <= 1; 1 = off)"),
    # the strategies after the first three (fmus/controller/README.md section 7a); appended as well
    ("lyapunov.displacement_weight", "lyapunov_displacement_weight", "1",
     "Lyapunov strategy: weight w of Q = blockdiag(w K, M) in A^T P + P A = -Q on the nominal structure (> 0)"),
    ("bang_bang.ground_velocity_cutoff", "ground_velocity_cutoff_rad_per_s", "rad/s",
     "Decentralized bang-bang: corner wc of the leaky integral u' = xg'' - wc u estimating the ground velocity (> 0)"),
    ("friction.gain", "friction_gain_N_per_m", "N/m",
     "Modulated homogeneous friction: gain g of the friction level g |P[x1]|, P[x1] the stroke at its last "
     "local extremum (> 0)"),
)

#: SCALARS added after the first release: their variables follow the outputs in the variable table, so that
#: the value references of every earlier variable are unchanged (value reference = position in the table).
APPENDED_SCALARS = ("identification.dead_zone", "identification.leakage", "identification.gain_margin",
                    "lyapunov.displacement_weight", "bang_bang.ground_velocity_cutoff", "friction.gain")

# Declared range of each parameter (VarSpec keywords): ControllerConfig.__post_init__'s rules.
# A rule between several parameters is stated in ``rule`` and checked by ControllerConfig.
POSITIVE = {"min": 0.0, "min_exclusive": True}
NON_NEGATIVE = {"min": 0.0}
SENSOR_RANGE = {"min": 0.0, "min_exclusive": True, "max": 1e12}
SCALAR_RANGES = {
    "passive_voltage": NON_NEGATIVE,
    "v_max": POSITIVE,
    "reference.zeta": POSITIVE,
    "reference.omega": POSITIVE,
    "reference.kappa": {**POSITIVE, "rule": "communication step < 2 m1_min / kappa"},
    "identification.lambda1": NON_NEGATIVE,
    "identification.lambda2": {"min": 0.0, "max": 2.0, "max_exclusive": True},
    "identification.mu": POSITIVE,
    "identification.L": {**NON_NEGATIVE, "rule": "<= 1/identification.sigma_1"},
    "identification.sigma_1": POSITIVE,
    "inverse.delta": POSITIVE,
    "lqg.accel_weight": NON_NEGATIVE,
    "lqg.force_weight": POSITIVE,
    "lqg.ground_accel_intensity": POSITIVE,
    "lqg.accel_noise_intensity": POSITIVE,
    "lqg.disp_noise_intensity": POSITIVE,
    "range.displacement": SENSOR_RANGE,
    "range.velocity": SENSOR_RANGE,
    "range.acceleration": SENSOR_RANGE,
    "range.force": SENSOR_RANGE,
    "identification.dead_zone": NON_NEGATIVE,
    "identification.leakage": {**NON_NEGATIVE, "rule": "communication step * identification.leakage < 1"},
    "identification.gain_margin": {"min": 0.0, "min_exclusive": True, "max": 1.0},
    "lyapunov.displacement_weight": POSITIVE,
    "bang_bang.ground_velocity_cutoff": POSITIVE,
    "friction.gain": POSITIVE,
}


def vector_range(name: str, n_stories: int = 3) -> dict:
    """Declared range of one entry of a vector parameter (ControllerConfig.__post_init__).

    Parameters
    ----------
    name : str
        The entry's FMU name, e.g. ``damper_initial.a0``.
    n_stories : int
        Stories of the FMU (theta_S has 2N + 1 entries, the last the floor mass).

    Returns
    -------
    dict
        VarSpec range keywords (``min``, ``max``, exclusivity, ``rule``).
    """
    group, _, entry = name.partition(".")
    if name.startswith("identification.Gamma["):
        return {**NON_NEGATIVE, "rule": "communication step * Gamma < 2"}
    if name.startswith("adaptation.P["):
        return NON_NEGATIVE
    if group == "damper_lower":  # a passive device; a0_hat > 0 keeps the observer stable
        return POSITIVE if entry == "a0" else NON_NEGATIVE
    if group == "damper_initial":  # > 0: it defines the identification coordinates
        return {**POSITIVE, "rule": f">= damper_lower.{entry} and <= damper_upper.{entry}"}
    if group == "damper_upper":  # >= the initial estimate, which is > 0
        return {**POSITIVE, "rule": f">= damper_initial.{entry}"}
    i = name[name.index("[") + 1:-1]
    mass = i == str(2 * n_stories + 1)  # theta_S's last entry, a floor mass: > 0; K, C entries have either sign
    if name.startswith("structure_initial["):
        return {**(POSITIVE if mass else {}), "rule": f">= structure_lower[{i}] and <= structure_upper[{i}]"}
    if name.startswith("structure_lower["):
        return POSITIVE if mass else {}
    if name.startswith("structure_upper["):
        return {**(POSITIVE if mass else {}), "rule": f">= structure_initial[{i}]"}
    raise KeyError(name)


@functools.lru_cache(maxsize=None)
def vector_parameters(n_stories: int) -> tuple:
    """The vector parameters: (FMU names, ControllerConfig field, units, description); the
    theta_S vectors have 2N + 1 entries.

    Parameters
    ----------
    n_stories : int
        Stories of the FMU.

    Returns
    -------
    tuple
    """
    nt = 2 * int(n_stories) + 1
    _, units, gain_units = theta_text(n_stories)
    r = range(1, nt + 1)
    return (
        ([f"identification.Gamma[{i}]" for i in range(1, 6)], "Gamma_diag", ("1/s",) * 5,
         "Gain of the normalised gradient law (eq 5) for parameter {i} in scaled coordinates (>= 0; h Gamma < 2)"),
        ([f"adaptation.P[{i}]" for i in r], "P_diag", gain_units,
         "Adaptation gain of eq 13 for theta_S[{i}] = {theta} (>= 0)"),
        ([f"damper_initial.{n}" for n in DAMPER_NAMES], "damper_initial_estimates", DAMPER_UNITS,
         "Initial estimate of the damper's {name}"),
        ([f"damper_lower.{n}" for n in DAMPER_NAMES], "damper_lower_bounds", DAMPER_UNITS,
         "Projection: lower bound of the damper's {name} estimate (>= 0; > 0 for a0)"),
        ([f"damper_upper.{n}" for n in DAMPER_NAMES], "damper_upper_bounds", DAMPER_UNITS,
         "Projection: upper bound of the damper's {name} estimate"),
        ([f"structure_initial[{i}]" for i in r], "structure_initial_estimates", units,
         "Initial estimate of theta_S[{i}] = {theta}"),
        ([f"structure_lower[{i}]" for i in r], "structure_lower_bounds", units,
         "Projection: lower bound of theta_S[{i}] = {theta}"),
        ([f"structure_upper[{i}]" for i in r], "structure_upper_bounds", units,
         "Projection: upper bound of theta_S[{i}] = {theta}"),
    )


#: The nominal matrices: (FMU name stem, ControllerConfig field, unit, what).
MATRICES = (("nominal.mass_matrix", "nominal_mass_matrix", "kg", "mass"),
            ("nominal.stiffness_matrix", "nominal_stiffness_matrix", "N/m", "stiffness"),
            ("nominal.damping_matrix", "nominal_damping_matrix", "N.s/m", "damping"))


def fmu_parameters(fields: dict) -> dict:
    """MRController.fmu parameter values from ControllerConfig field values (a vector field
    gives its five entries), e.g. ``fmu_parameters(law.IDENTIFICATION_EXPERIMENT)``.

    Parameters
    ----------
    fields : dict
        ControllerConfig field -> value (a vector field: its five entries).

    Returns
    -------
    dict
        MRController.fmu name -> value.

    Raises
    ------
    KeyError
        For a field that is not an FMU parameter.
    """
    out = {}
    for name, field, _, _ in SCALARS:
        if field in fields:
            out[name] = float(fields[field])
    for names, field, _, _ in vector_parameters(1):
        if field in fields:
            stem = names[0][:names[0].index("[") + 1] if "[" in names[0] else None
            values = tuple(fields[field])
            if stem is not None:  # the entry count follows the value (theta_S: 2N + 1)
                names = [f"{stem}{i}]" for i in range(1, len(values) + 1)]
            out.update({n: float(v) for n, v in zip(names, values)})
    if "lqg_regulated_floor" in fields:
        out["lqg.regulated_floor"] = int(fields["lqg_regulated_floor"])
    unknown = (set(fields) - {f for _, f, _, _ in SCALARS} - {f for _, f, _, _ in vector_parameters(1)}
               - {"lqg_regulated_floor"})
    if unknown:
        raise KeyError(f"fields {sorted(unknown)}: not MRController.fmu parameters")
    return out


@functools.lru_cache(maxsize=16)  # ControllerConfig is frozen: one object per number of stories
def default_config(n_stories: int) -> "law.ControllerConfig":
    """ControllerConfig defaults, with the nominal structure sized for ``n_stories``.

    Parameters
    ----------
    n_stories : int
        Stories of the FMU.

    Returns
    -------
    ControllerConfig
    """
    if n_stories == 3:
        return law.ControllerConfig()
    m, c, k = sfm.mck_matrices(sfm.default_params(n_stories))
    return law.ControllerConfig(nominal_mass_matrix=m, nominal_damping_matrix=c, nominal_stiffness_matrix=k)


#: Two-parameter rules and step limits of the law's messages, in the FMU's names (longest first).
_RULE_PHRASES = (
    ("0 <= L <= 1/sigma_1", "0 <= identification.L <= 1/identification.sigma_1"),
    ("0 <= lambda2 < 2", "0 <= identification.lambda2 < 2"),
    ("0 < gain_margin <= 1", "0 < identification.gain_margin <= 1"),
    ("sum(Gamma_diag)", "sum(identification.Gamma)"),
    ("dt_s * max(Gamma_diag)", "h * max(identification.Gamma)"),
    ("dt_s * Gamma_trace_max", "h * sum(identification.Gamma) (the trace cap of eq 6)"),
    ("dt_s * leakage_per_s", "h * identification.leakage"),
    ("dt_s * kappa", "h * reference.kappa"),
    ("2 m1_min", "2 structure_lower[2N+1]"),
    ("Reduce Gamma_diag", "Reduce identification.Gamma"),
    ("Reduce kappa", "Reduce reference.kappa"),
    ("limit dt_s <", "limit h <"),
)


def _config_field_names(n_stories: int) -> dict:
    """ControllerConfig field -> FMU name(s): a str, or a list for a vector field."""
    out = {field: name for name, field, _, _ in SCALARS}
    out.update({field: list(names) for names, field, _, _ in vector_parameters(n_stories)})
    out["damper_story"] = "damper_story"
    out["damper_stories"] = [f"system.damper[{i}]" for i in range(1, n_stories + 1)]
    out["strategy"] = "strategy"
    out["a0_sensitivity"] = "identification.a0_sensitivity"
    out["lqg_regulated_floor"] = "lqg.regulated_floor"
    return out


def fmu_message(text: str, n_stories: int = 3) -> str:
    """A message of ``ControllerConfig`` or ``validate_step_size`` in MRController.fmu's names.

    The law names its dataclass fields (``ControllerConfig.observer_gain_L``, ``dt_s``); the
    user of the FMU, or of a scenario's ``[controller.parameters]``, set FMU variables
    (``identification.L``, the communication step). Every field, entry and two-parameter rule
    is rewritten to those names, e.g. ``identification.L = 1.0 m/(N s): must satisfy 0 <=
    identification.L <= 1/identification.sigma_1 = ...``.

    Parameters
    ----------
    text : str
        The law's message.
    n_stories : int
        Stories of the FMU (the nominal structure's entries).

    Returns
    -------
    str
        The message in FMU names.
    """
    import re

    names = _config_field_names(n_stories)

    def field(m):
        name, index = names.get(m.group(1)), m.group(2)
        if name is None:
            return m.group(0)
        if isinstance(name, str):
            return name
        if index is not None:
            return name[int(index)]
        return f"{name[0]} .. {name[-1]}"

    stems = {field: stem for stem, field, _, _ in MATRICES}
    text = re.sub(r"ControllerConfig\.(nominal_\w+_matrix)\[(\d+)\]\[(\d+)\]",
                  lambda m: f"{stems[m.group(1)]}[{int(m.group(2)) + 1},{int(m.group(3)) + 1}]", text)
    text = re.sub(r"ControllerConfig\.(nominal_\w+_matrix)", lambda m: stems[m.group(1)], text)
    text = re.sub(r"ControllerConfig\.(\w+)(?:\[(\d+)\])?(?: \([^)]*\))?", field, text)
    # the bounds by name, as the C build says them
    text = re.sub(r"(damper|structure)_initial([.\[])([\w\]]+) = (.*?): must lie within the bounds \[",
                  lambda m: (f"{m.group(1)}_initial{m.group(2)}{m.group(3)} = {m.group(4)}: must lie within "
                             f"the bounds {m.group(1)}_lower{m.group(2)}{m.group(3)} .. {m.group(1)}_upper"
                             f"{m.group(2)}{m.group(3)} = ["), text)
    for phrase, fmu in _RULE_PHRASES:
        text = text.replace(phrase, fmu.replace("2N+1", str(2 * n_stories + 1)))
    if text.startswith("dt_s = "):
        text = "communication step h = " + text[len("dt_s = "):]
    return text


def config_from_parameters(get, n_stories: int) -> "law.ControllerConfig":
    """The law's configuration from the FMU's parameter values, checked.

    Parameters
    ----------
    get : callable
        ``get(fmu_name)`` -> the parameter's current value.
    n_stories : int
        Stories of the FMU.

    Returns
    -------
    ControllerConfig

    Raises
    ------
    ValueError
        A broken rule, named in the FMU's variables (:func:`fmu_message`).
    """
    sensitivity = get("identification.a0_sensitivity")
    if sensitivity not in (0, 1):
        raise ValueError(f"identification.a0_sensitivity = {sensitivity!r}: must be 0 or 1")
    for i in range(1, n_stories + 1):
        flag = get(f"system.damper[{i}]")
        if flag not in (0, 1):
            raise ValueError(f"system.damper[{i}] = {flag!r}: must be 0 or 1")
    kwargs = {"strategy": get("strategy"), "a0_sensitivity": bool(sensitivity),
              "lqg_regulated_floor": get("lqg.regulated_floor")}
    for name, field, _, _ in SCALARS:
        kwargs[field] = get(name)
    for names, field, _, _ in vector_parameters(n_stories):
        kwargs[field] = tuple(get(name) for name in names)
    floors = range(1, n_stories + 1)
    for stem, field, _, _ in MATRICES:
        kwargs[field] = tuple(tuple(get(f"{stem}[{i},{j}]") for j in floors) for i in floors)
    kwargs["damper_story"] = get("damper_story")
    kwargs["damper_stories"] = tuple(i for i in floors if get(f"system.damper[{i}]") == 1)
    try:
        return dataclasses.replace(default_config(n_stories), **kwargs)
    except ValueError as exc:
        raise ValueError(fmu_message(str(exc), n_stories)) from None


def check_step_size(config: "law.ControllerConfig", step_s: float, n_stories: int = 3) -> None:
    """``law.validate_step_size`` with its message in the FMU's names.

    Parameters
    ----------
    config : ControllerConfig
        The law's configuration.
    step_s : float
        Communication step h [s].
    n_stories : int
        Stories of the FMU.

    Raises
    ------
    ValueError
        If a discrete step-size limit is broken (:func:`fmu_message`).
    """
    try:
        law.validate_step_size(config, step_s)
    except ValueError as exc:
        raise ValueError(fmu_message(str(exc), n_stories)) from None


def input_names(n_stories: int) -> list:
    """The FMU's inputs, in value-reference order: today's first (floors 1 and 2, the ground
    acceleration, the damper force, the floor accelerations), then the floors above 2 and the
    other dampers' forces (issue 23), so that no earlier input's value reference moved.

    Parameters
    ----------
    n_stories : int
        Stories (one displacement, velocity, acceleration and other damper force per floor).

    Returns
    -------
    list of str
    """
    n = int(n_stories)
    low = range(1, min(n, 2) + 1)
    return ([f"displacement[{i}]" for i in low] + [f"velocity[{i}]" for i in low]
            + ["ground_acceleration", "damper_force"] + [f"absolute_acceleration[{i}]" for i in range(1, n + 1)]
            + [f"displacement[{i}]" for i in range(3, n + 1)] + [f"velocity[{i}]" for i in range(3, n + 1)]
            + [f"other_damper_force[{i}]" for i in range(1, n + 1)])


@functools.lru_cache(maxsize=None)
def input_layout(n_stories: int) -> dict:
    """Where each law input sits in :func:`input_names` (0-based positions).

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    dict
        ``displacement``, ``velocity``, ``absolute_acceleration``, ``other_damper_force``: lists of
        N positions (floor 1 first); ``ground_acceleration``, ``damper_force``: positions.
    """
    pos = {name: i for i, name in enumerate(input_names(n_stories))}
    floors = range(1, n_stories + 1)
    out = {key: [pos[f"{key}[{i}]"] for i in floors]
           for key in ("displacement", "velocity", "absolute_acceleration", "other_damper_force")}
    out["ground_acceleration"] = pos["ground_acceleration"]
    out["damper_force"] = pos["damper_force"]
    return out


def step_law(ctl: "law.MRControllerLaw", inputs, step_s: float) -> float:
    """One :meth:`MRControllerLaw.step` from the FMU's inputs in :func:`input_names` order.

    Parameters
    ----------
    ctl : MRControllerLaw
        The law.
    inputs : sequence of float
        The input values.
    step_s : float
        Communication step [s].

    Returns
    -------
    float
        The voltage [V].
    """
    pick = _input_pickers(ctl.n_stories)
    return ctl.step(pick[0](inputs), pick[1](inputs), inputs[pick[4]], inputs[pick[5]], pick[2](inputs), step_s,
                    pick[3](inputs))


@functools.lru_cache(maxsize=None)
def _input_pickers(n_stories: int) -> tuple:
    """``(displacement, velocity, absolute_acceleration, other_damper_force)`` pickers, each
    ``f(inputs) -> list`` (operator.itemgetter, one C call), then the ground acceleration's and
    the damper force's positions (:func:`input_layout`)."""
    lay = input_layout(n_stories)

    def picker(positions):
        get = operator.itemgetter(*positions)
        return (lambda seq: [get(seq)]) if len(positions) == 1 else (lambda seq: list(get(seq)))

    return (tuple(picker(lay[key]) for key in ("displacement", "velocity", "absolute_acceleration",
                                                "other_damper_force"))
            + (lay["ground_acceleration"], lay["damper_force"]))


def output_names(n_stories: int) -> list:
    """The law's diagnostic outputs (every Real output), in value-reference order.

    Parameters
    ----------
    n_stories : int
        Stories (theta_S has 2N + 1 entries).

    Returns
    -------
    list of str
    """
    return (["voltage", "command_force", "estimated_force", "identification_error", "observer_state"]
            + [f"damper_estimate.{d}" for d in DAMPER_NAMES]
            + [f"structure_estimate[{i}]" for i in range(1, 2 * n_stories + 2)] + ["reference_error"])


def variable_table(n_stories: int) -> list:
    """The FMU's variables, in value-reference order (the one place each is described).

    Parameters
    ----------
    n_stories : int
        Stories of the FMU.

    Returns
    -------
    list of VarSpec
    """
    return list(_variable_table(n_stories))


@functools.lru_cache(maxsize=None)
def _variable_table(n_stories: int) -> tuple:
    """:func:`variable_table`, built once (per number of stories) and shared: VarSpec is frozen."""
    V = fmi.VarSpec
    cfg = default_config(n_stories)
    floors = range(1, n_stories + 1)
    texts = {"displacement": ("m", "Floor {i} displacement relative to the ground"),
             "velocity": ("m/s", "Floor {i} velocity relative to the ground"),
             "absolute_acceleration": ("m/s2", "Absolute acceleration of floor {i} (used by the clipped-optimal and "
                                       "Lyapunov strategies)"),
             "other_damper_force": ("N", "Force of the damper in story {i} when that is another controller's damper "
                                    "(0 otherwise; the adaptive law uses story damper_story + 1's, the Kalman filter "
                                    "every damper story's)")}
    table = []
    for name in input_names(n_stories):
        if name == "ground_acceleration":
            table.append(V(name, "input", "m/s2", "Ground acceleration xg''"))
        elif name == "damper_force":
            table.append(V(name, "input", "N", "Measured force of this controller's damper (produced with the "
                                               "previous voltage)"))
        else:
            key, i = name[:-1].split("[")
            unit, text = texts[key]
            table.append(V(name, "input", unit, text.format(i=i)))
    table += [V("strategy", "parameter", "1",
                f"Control strategy [-]: {law.STRATEGY_PASSIVE} = passive (constant passive_voltage), "
                f"{law.STRATEGY_ADAPTIVE} = fully adaptive (the paper), "
                f"{law.STRATEGY_CLIPPED_OPTIMAL} = clipped-optimal (Dyke et al. 1996), "
                f"{law.STRATEGY_LYAPUNOV} = Lyapunov, {law.STRATEGY_DECENTRALIZED_BANG_BANG} = decentralized "
                f"bang-bang, {law.STRATEGY_MAXIMUM_ENERGY_DISSIPATION} = maximum energy dissipation, "
                f"{law.STRATEGY_MODULATED_HOMOGENEOUS_FRICTION} = modulated homogeneous friction "
                "(Jansen & Dyke 2000)", cfg.strategy, type="Integer",
                min=min(law.STRATEGY_NAMES), max=max(law.STRATEGY_NAMES))]
    table += [V("identification.a0_sensitivity", "parameter", "1",
                "1 = the a0 regressor uses the total derivative of the observer state (default; "
                "see fmus/controller/README.md), 0 = the paper's literal regressor -|x'| z_hat [-]",
                int(cfg.a0_sensitivity), type="Integer", min=0, max=1)]
    table += [V(name, "parameter", unit, text, getattr(cfg, field), **SCALAR_RANGES[name])
              for name, field, unit, text in SCALARS if name not in APPENDED_SCALARS]
    theta_texts = theta_text(n_stories)[0]
    for names, field, units, text in vector_parameters(n_stories):
        values = getattr(cfg, field)
        for i, (name, unit) in enumerate(zip(names, units)):
            desc = text.format(i=i + 1, name=DAMPER_NAMES[i % 5], theta=theta_texts[i % len(theta_texts)])
            table.append(V(name, "parameter", unit, desc, values[i], **vector_range(name, n_stories)))
    for stem, field, unit, what in MATRICES:
        values = getattr(cfg, field)
        for i in floors:
            for j in floors:
                diag = POSITIVE if (i == j and what == "mass") else {}  # K, C: only the matrix rule
                table.append(V(f"{stem}[{i},{j}]", "parameter", unit,
                               f"Nominal building: {what} matrix entry ({i}, {j}) (the reference controller's theta_S "
                               "and the clipped-optimal and Lyapunov designs; symmetric, the mass matrix positive "
                               "definite, the others positive semi-definite)", values[i - 1][j - 1],
                               **diag, rule="the matrix symmetric, M positive definite, K and C positive semi-definite"))
    table += [
        V("voltage", "output", "V", "Damper voltage for [t_k, t_k+1), computed from the inputs at t_k; in [0, v_max]"),
        V("command_force", "output", "N", "Command force fc of the last sample (adaptive, clipped-optimal; modulated "
          "homogeneous friction: the friction level g |P[x1]|; 0 in the other strategies)"),
        V("estimated_force", "output", "N", "Force predicted by the identified LuGre model at the last sample"),
        V("identification_error", "output", "N", "Identification error eps = estimated_force - damper_force"),
        V("observer_state", "output", "m", "Observer state z_hat of the identified LuGre model"),
    ]
    table += [V(f"damper_estimate.{n}", "output", u, f"Current estimate of the damper's {n}")
              for n, u in zip(DAMPER_NAMES, DAMPER_UNITS)]
    table += [V(f"structure_estimate[{i}]", "output", u, f"Current estimate of theta_S[{i}] = {t}")
              for i, (t, u) in enumerate(zip(*theta_text(n_stories)[:2]), start=1)]
    table += [
        V("reference_error", "output", "m/s", "Reference error xi = x1' + q of the adaptive reference controller"),
        V("sensor_saturation_count", "output", "1",
          "Number of measurements saturated to the sensor ranges so far [-]", type="Integer"),
    ]
    # parameters added later: after everything else, so that no earlier value reference moved
    table += [V(name, "parameter", unit, text, getattr(cfg, field), **SCALAR_RANGES[name])
              for name, field, unit, text in SCALARS if name in APPENDED_SCALARS]
    table += [V("lqg.regulated_floor", "parameter", "1",
                "Clipped-optimal: the floor whose absolute acceleration the LQR cost weights, 0 = every floor "
                f"with the same weight [-] (0 <= value <= {n_stories}; Dyke et al. 1996: {n_stories}, the top floor)",
                cfg.lqg_regulated_floor, type="Integer", min=0, max=n_stories)]
    # issue 23: the damper's story and the system's damper stories
    table += [V("damper_story", "parameter", "1",
                "The story j of this controller's damper, between floors j-1 and j: theta_S is row j's, the stroke "
                f"the drift of story j [-] (1 <= value <= {n_stories}; system.damper[j] must be 1)",
                cfg.damper_story, type="Integer", min=1,
                rule=f"<= {n_stories} and system.damper[damper_story] = 1")]
    table += [V(f"system.damper[{i}]", "parameter", "1",
                f"1 if the system has a damper in story {i}, else 0: the clipped-optimal and Lyapunov designs take "
                "every damper story [-]", int(i in cfg.damper_stories), type="Integer",
                rule="0 or 1; 1 for the story damper_story")
              for i in floors]
    return tuple(table)


class MRController(Fmi2Slave):
    """Fully adaptive MR-damper controller (adaptive inverse + adaptive reference) and baselines."""

    author = fmi.AUTHOR
    description = ("Sampled MR-damper controller: passive, fully adaptive (adaptive inverse control of the "
                   "damper + adaptive reference control of floor 1) or clipped-optimal (H2/LQG); voltage output")
    version = fmi.VERSION
    license = fmi.LICENSE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        options = fmi.read_build_options(kwargs.get("resources"))
        self.n_stories = n = int(options.get("n_stories", 3))
        self.table = variable_table(n)
        self.w = fmi.Wiring(self, self.table)
        w = self.w
        self._in = w.indices(input_names(n))
        self._out = w.indices(output_names(n))
        contiguous = self._out == list(range(self._out[0], self._out[0] + len(self._out)))
        self._out_slice = slice(self._out[0], self._out[0] + len(self._out)) if contiguous else None
        self._sat = w.index["sensor_saturation_count"]
        self.law = None
        self._checked_h = None

    def _config(self):
        return config_from_parameters(self.w.get, self.n_stories)

    def exit_initialization_mode(self):
        def build():
            self.law = law.MRControllerLaw(self._config(), self.n_stories)

        self.w.initialize(build)

    def do_step(self, current_time, step_size):
        w = self.w
        msg = w.step_rejection(step_size, self._in)
        if msg:
            return w.discard(msg)
        if step_size != self._checked_h:
            try:
                check_step_size(self.law.config, step_size, self.n_stories)
            except ValueError as exc:
                return w.discard(f"step rejected: {exc}")
            self._checked_h = step_size
        v = w.values
        i = self._in
        ctl = self.law
        try:
            step_law(ctl, [v[j] for j in i], step_size)
        except ValueError as exc:  # raised before any state changes (the law checks first)
            return w.discard(f"step at t = {current_time!r} s rejected: {exc}")
        except Exception as exc:  # noqa: BLE001 - never into pythonfmu
            w.latch(f"step at t = {current_time!r} s failed: {type(exc).__name__}: {exc}; reset the instance")
            return False
        outs = ((ctl.voltage_V, ctl.command_force_N, ctl.estimated_force_N, ctl.identification_error_N,
                 ctl.z_hat_m) + ctl.damper_estimates + tuple(ctl.theta_S_hat)
                + (ctl.xi_m_per_s,))
        if not math.isfinite(sum(outs)):  # cannot happen by design (projection, saturation): a safety net
            w.latch(f"step at t = {current_time!r} s: the control law produced a non-finite value; "
                    "reset the instance")
            return False
        if self._out_slice is not None:
            v[self._out_slice] = outs
        else:
            for j, x in zip(self._out, outs):
                v[j] = x
        v[self._sat] = ctl.saturation_count
        return True

    def _get_fmu_state(self):
        return self.w.get_state(self.law.get_state() if self.law is not None else ())

    def _set_fmu_state(self, state):
        self.w.restore(state, lambda hidden: self.law is not None and self.law.set_state(hidden))

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        return fmi.finish_model_description(root, self.table, fmi.DEFAULT_STEP_S)
