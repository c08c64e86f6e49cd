"""N-floor linear building, dampers in any story: physics only.

Equation of motion (paper eq. 8 generalised; sign convention of DESIGN.md section 2)::

    M x'' + C x' + K x = Gamma f - M 1 xg''

* ``x`` (N) floor displacements relative to the ground [m] (lateral, floor 1 at the bottom);
* ``M`` [kg], ``C`` [N s/m], ``K`` [N/m]: any symmetric N x N matrices with M positive definite
  and C, K positive semi-definite (:class:`BuildingMatrices`). A shear frame is one way to write
  them (:meth:`BuildingMatrices.from_shear_frame`; story ``i`` connects floor ``i-1`` to floor
  ``i``, floor 0 being the ground)::

      K = [[k1+k2, -k2,    0, ...],
           [-k2,  k2+k3, -k3, ...],
           ...
           [ ...,  -kN,  kN]]

* ``f = (f_1..f_N)`` [N]: the force of the damper in story ``j`` (between floor ``j-1`` and floor
  ``j``), positive when it resists a positive drift velocity of story ``j``; 0 in a story
  without a damper. Column ``j`` of ``Gamma`` is ``-e_j + e_{j-1}`` (``e_0 = 0``): the force
  pushes floor ``j`` with ``-f_j`` and floor ``j-1`` with ``+f_j``. For ``j = 1`` this is the
  paper's ``gamma = (-1, 0, ..., 0)``;
* ``xg''`` ground acceleration [m/s^2]; ``1`` the vector of ones.

Outputs (DESIGN.md section 2):

* absolute floor acceleration ``xa'' = x'' + 1 xg'' = M^-1 (Gamma f - C x' - K x)``:
  direct feedthrough of every ``f_j``, none of ``xg''`` (it cancels exactly);
* inter-story drift ``d_i = x_i - x_{i-1}`` and drift velocity ``d_i' = x_i' - x_{i-1}'``
  with ``x_0 = 0``.

State space: ``s = [x; x']`` (2N), input ``u = [xg''; f_1..f_N]`` (N + 1), ``s' = A s + B u``.
With the inputs held constant over a step (zero-order hold, which is what a co-simulation
master does with the inputs of one communication step) the update ``s+ = Ad s + Bd u`` is exact,
``Ad, Bd`` from one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``
(Van Loan 1978).

This module never imports pythonfmu: the physics stays apart from the FMU class
(``shear_frame_fmu.py``), which only wires variables to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh, expm

from ..constants import DEFAULT_STEP_S

__all__ = [
    "ShearFrameParams",
    "BuildingMatrices",
    "check_matrices",
    "rayleigh_damping",
    "dyke1996_published",
    "default_matrices",
    "as_matrices",
    "force_matrix",
    "dyke1996_params",
    "dyke1996_published_matrices",
    "uniform_params",
    "mck_matrices",
    "state_space",
    "output_matrix",
    "acceleration_matrix",
    "output_names",
    "natural_frequencies_hz",
    "discretize_zoh",
    "computability_error",
    "ShearFrame",
]

#: Floor mass of the Dyke et al. (1996) 3-story laboratory model [kg].
DYKE1996_FLOOR_MASS_KG = 98.3
#: Story stiffnesses fitted to the published Dyke et al. (1996) K [N/m] (DESIGN.md section 3).
DYKE1996_STIFFNESSES_N_PER_M = (5.16e5, 6.84e5, 6.84e5)
#: Story damping coefficients reproducing the published Dyke et al. (1996) C [N s/m].
DYKE1996_DAMPING_N_S_PER_M = (125.0, 50.0, 50.0)


def _as_float_tuple(name, values):
    """Return ``values`` as a tuple of Python floats; ValueError naming ``name`` otherwise."""
    try:
        seq = tuple(values)
    except TypeError:
        raise ValueError(f"{name} = {values!r}: must be a sequence of numbers") from None
    out = []
    for i, value in enumerate(seq, start=1):
        try:
            out.append(float(value))
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{i}] = {value!r}: must be a real number") from None
    return tuple(out)


@dataclass(frozen=True)
class ShearFrameParams:
    """Story properties of an N-story shear frame (paper eq. 8; DESIGN.md sections 2-3).

    Story ``i`` (1-based) is floor ``i`` with its mass and the columns below it, which connect
    it to floor ``i-1`` (floor 0 = ground). Sequences are converted to tuples of floats.

    Attributes
    ----------
    masses_kg : tuple of float
        Floor masses ``m_i`` [kg], each finite and > 0.
        Default benchmark (``dyke1996_params``): 98.3 kg each, Dyke et al. (1996).
    stiffnesses_N_per_m : tuple of float
        Story stiffnesses ``k_i`` [N/m], each finite and > 0.
        Default benchmark: 5.16e5, 6.84e5, 6.84e5 N/m, fitted to the published Dyke et al.
        (1996) K (reproduces every entry but K22, 0.15 % low; see README.md).
    damping_N_s_per_m : tuple of float
        Story damping coefficients ``c_i`` [N s/m], each finite and >= 0.
        Default benchmark: 125, 50, 50 N s/m, reproducing the published Dyke et al. (1996) C
        exactly.

    Raises
    ------
    ValueError
        If the lengths differ or are 0, or a value breaks its rule; the message names the
        parameter as ``mass[i]`` / ``stiffness[i]`` / ``damping[i]`` (1-based story), the value
        and the rule.
    """

    masses_kg: tuple[float, ...]
    stiffnesses_N_per_m: tuple[float, ...]
    damping_N_s_per_m: tuple[float, ...]

    def __post_init__(self):
        m = _as_float_tuple("mass", self.masses_kg)
        k = _as_float_tuple("stiffness", self.stiffnesses_N_per_m)
        c = _as_float_tuple("damping", self.damping_N_s_per_m)
        if not (len(m) == len(k) == len(c)) or len(m) < 1:
            raise ValueError(
                f"len(masses_kg), len(stiffnesses_N_per_m), len(damping_N_s_per_m) = "
                f"{len(m)}, {len(k)}, {len(c)}: must be equal and >= 1"
            )
        for i, value in enumerate(m, start=1):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"mass[{i}] = {value!r} kg: must be finite and > 0")
        for i, value in enumerate(k, start=1):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"stiffness[{i}] = {value!r} N/m: must be finite and > 0")
        for i, value in enumerate(c, start=1):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"damping[{i}] = {value!r} N s/m: must be finite and >= 0")
        object.__setattr__(self, "masses_kg", m)
        object.__setattr__(self, "stiffnesses_N_per_m", k)
        object.__setattr__(self, "damping_N_s_per_m", c)

    @property
    def n_stories(self) -> int:
        """Number of stories N (= number of floors above the ground)."""
        return len(self.masses_kg)


def dyke1996_params() -> ShearFrameParams:
    """The shear frame nearest the Dyke, Spencer, Sain & Carlson (1996) 3-story model.

    The default benchmark is the published matrices (:func:`dyke1996_published`); these story
    values are the nearest shear frame (the controller's default nominal model).

    As commonly reproduced (DESIGN.md section 3): ``M = 98.3 I kg``,
    ``K = 1e5 [[12.0, -6.84, 0], [-6.84, 13.7, -6.84], [0, -6.84, 6.84]] N/m``,
    ``C = [[175, -50, 0], [-50, 100, -50], [0, -50, 50]] N s/m``. That K is not of shear-frame
    form (K22 = 13.7e5 but k2 + k3 = 13.68e5); the story values k = 5.16e5, 6.84e5, 6.84e5 N/m
    and c = 125, 50, 50 N s/m reproduce every entry but K22 (0.15 % low). Undamped modes:
    5.440, 15.810, 23.631 Hz (published K: 5.457, 15.811, 23.638 Hz; the paper rounds to
    5.5, 15.8, 23.6 Hz). See README.md.

    Returns
    -------
    ShearFrameParams
    """
    return ShearFrameParams(
        masses_kg=(DYKE1996_FLOOR_MASS_KG,) * 3,
        stiffnesses_N_per_m=DYKE1996_STIFFNESSES_N_PER_M,
        damping_N_s_per_m=DYKE1996_DAMPING_N_S_PER_M,
    )


def default_params(n_stories: int = 3) -> ShearFrameParams:
    """Default story values for ``n_stories``: :func:`dyke1996_params` for 3, otherwise a
    uniform frame with its upper-story values (98.3 kg, 6.84e5 N/m, 50 N s/m). The structure
    FMU's default for 3 stories is the published matrices (:func:`default_matrices`)."""
    if n_stories == 3:
        return dyke1996_params()
    d = dyke1996_params()
    return uniform_params(n_stories, d.masses_kg[1], d.stiffnesses_N_per_m[1], d.damping_N_s_per_m[1])


def dyke1996_published_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M [kg], C [N s/m], K [N/m] of Dyke et al. (1996) exactly as commonly reproduced.

    DESIGN.md section 3. This K is not of shear-frame form (K22); :func:`dyke1996_published`
    gives them as :class:`BuildingMatrices` (the default benchmark).

    Returns
    -------
    tuple of ndarray
        ``(M, C, K)``.
    """
    m = DYKE1996_FLOOR_MASS_KG * np.eye(3)
    c = np.array([[175.0, -50.0, 0.0], [-50.0, 100.0, -50.0], [0.0, -50.0, 50.0]])
    k = 1e5 * np.array([[12.0, -6.84, 0.0], [-6.84, 13.7, -6.84], [0.0, -6.84, 6.84]])
    return m, c, k


def uniform_params(n_stories, mass_kg, stiffness_N_per_m, damping_N_s_per_m) -> ShearFrameParams:
    """Shear frame with ``n_stories`` identical stories (mass [kg], stiffness [N/m], damping
    [N s/m] per story). Its undamped frequencies have the closed form
    ``w_j = 2 sqrt(k/m) sin((2j-1) pi / (2(2N+1)))``, j = 1..N.

    Parameters
    ----------
    n_stories : int
        Stories.
    mass_kg : float
        Each floor's mass [kg].
    stiffness_N_per_m : float
        Each story's stiffness [N/m].
    damping_N_s_per_m : float
        Each story's damping [N s/m].

    Returns
    -------
    ShearFrameParams
    """
    if isinstance(n_stories, bool) or not isinstance(n_stories, (int, np.integer)) or n_stories < 1:
        raise ValueError(f"n_stories = {n_stories!r}: must be an integer >= 1")
    n = int(n_stories)
    return ShearFrameParams(
        masses_kg=(mass_kg,) * n,
        stiffnesses_N_per_m=(stiffness_N_per_m,) * n,
        damping_N_s_per_m=(damping_N_s_per_m,) * n,
    )


def _tridiagonal_shear_form(story_values):
    """``[[v1+v2, -v2, ...], [-v2, v2+v3, -v3, ...], ..., [..., -vN, vN]]``."""
    v = np.asarray(story_values, dtype=float)
    n = v.size
    diag = v.copy()
    diag[:-1] += v[1:]
    out = np.diag(diag)
    if n > 1:
        idx = np.arange(n - 1)
        out[idx, idx + 1] = -v[1:]
        out[idx + 1, idx] = -v[1:]
    return out


#: Relative tolerance of the symmetry and semi-definiteness checks (of the largest entry).
SYMMETRY_RTOL = 1e-9
#: FMU variable names (ShearFrame.fmu) and units of M, K, C: the default names in messages.
FMU_MATRIX_NAMES = ("mass_matrix", "stiffness_matrix", "damping_matrix")
MATRIX_UNITS = ("kg", "N/m", "N s/m")


def _as_matrix(name, unit, value, n=None):
    """``value`` as an n x n float array; ValueError naming ``name`` otherwise."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a square matrix of real numbers") from None
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] < 1:
        shape = " x ".join(str(d) for d in a.shape) or "a scalar"
        raise ValueError(f"{name}: {shape}: must be a square N x N matrix (a list of N rows of N numbers)")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name}: {a.shape[0]} x {a.shape[0]}: must be {n} x {n} (N = {n} floors)")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = bad[0]
        raise ValueError(f"{name}[{i + 1},{j + 1}] = {float(a[i, j])!r} {unit}: must be finite")
    return a


def check_matrices(M, K, C, names=FMU_MATRIX_NAMES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check the matrices of a linear building; return them as float arrays (copies).

    Rules: square N x N (N from M), finite, symmetric (``|A_ij - A_ji| <= 1e-9 max|A|``),
    M positive definite (every eigenvalue > 0), K and C positive semi-definite (every
    eigenvalue >= ``-1e-9 max|A|``, the round-off of a singular matrix's eigenvalues).

    Parameters
    ----------
    M, K, C : array_like
        Mass [kg], stiffness [N/m] and damping [N s/m] matrices.
    names : tuple of str
        The names of M, K, C in messages (default: the FMU variables ``mass_matrix``,
        ``stiffness_matrix``, ``damping_matrix``; entries written ``name[i,j]``, 1-based).

    Returns
    -------
    tuple of ndarray
        ``(M, K, C)``.

    Raises
    ------
    ValueError
        One line naming the matrix and the offending entry (``stiffness_matrix[1,3] = ...``)
        or eigenvalue, the value and the rule.
    """
    m = _as_matrix(names[0], MATRIX_UNITS[0], M)
    n = m.shape[0]
    k = _as_matrix(names[1], MATRIX_UNITS[1], K, n)
    c = _as_matrix(names[2], MATRIX_UNITS[2], C, n)
    for a, name, unit, definite in ((m, names[0], MATRIX_UNITS[0], True), (k, names[1], MATRIX_UNITS[1], False),
                                    (c, names[2], MATRIX_UNITS[2], False)):
        scale = float(np.max(np.abs(a)))
        with np.errstate(all="ignore"):
            asym = np.abs(a - a.T)
        if np.any(asym > SYMMETRY_RTOL * scale):
            i, j = np.unravel_index(int(np.argmax(asym)), asym.shape)
            i, j = min(i, j), max(i, j)
            raise ValueError(f"{name}[{i + 1},{j + 1}] = {float(a[i, j])!r} {unit}: must equal {name}[{j + 1},{i + 1}] = "
                             f"{float(a[j, i])!r} {unit} (the matrix must be symmetric, within {SYMMETRY_RTOL:g} of its "
                             f"largest entry)")
        with np.errstate(all="ignore"):
            eig = np.linalg.eigvalsh(a) if scale > 0 else np.zeros(n)
        low = int(np.argmin(eig))
        if definite and not eig[low] > 0.0:
            raise ValueError(f"{name}: eigenvalue {low + 1} of {n} = {float(eig[low])!r} {unit}: must be > 0 "
                             "(the mass matrix must be positive definite)")
        if not definite and eig[low] < -SYMMETRY_RTOL * scale:
            raise ValueError(f"{name}: eigenvalue {low + 1} of {n} = {float(eig[low])!r} {unit}: must be >= 0 "
                             f"(the matrix must be positive semi-definite, within {SYMMETRY_RTOL:g} of its largest "
                             "entry)")
    return m, k, c


@dataclass(frozen=True, eq=False)
class BuildingMatrices:
    """Mass, stiffness and damping matrices of the floor degrees of freedom, checked.

    Floors 1..N bottom to top, lateral. Checked by :func:`check_matrices` (square, finite,
    symmetric, M positive definite, K and C positive semi-definite); stored as read-only float
    arrays.

    Attributes
    ----------
    M : ndarray, shape (N, N)
        Mass matrix [kg].
    K : ndarray, shape (N, N)
        Stiffness matrix [N/m].
    C : ndarray, shape (N, N)
        Damping matrix [N s/m].
    names : tuple of str
        The names of M, K, C in messages (default: the FMU variables).

    Raises
    ------
    ValueError
        From :func:`check_matrices`.
    """

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    names: tuple = FMU_MATRIX_NAMES

    def __post_init__(self):
        m, k, c = check_matrices(self.M, self.K, self.C, self.names)
        for name, a in (("M", m), ("K", k), ("C", c)):
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    @property
    def n_stories(self) -> int:
        """Number of floors N (= stories)."""
        return self.M.shape[0]

    @property
    def diagonal_mass(self) -> bool:
        """True when M is diagonal (a lumped mass per floor)."""
        return not np.any(self.M - np.diag(np.diag(self.M)))

    @classmethod
    def from_shear_frame(cls, p: ShearFrameParams) -> "BuildingMatrices":
        """The matrices of a shear frame: ``M = diag(m)``, K and C tridiagonal of shear-frame form.

        Parameters
        ----------
        p : ShearFrameParams
            Story values.

        Returns
        -------
        BuildingMatrices
        """
        if not isinstance(p, ShearFrameParams):
            raise ValueError(f"p = {p!r}: must be a ShearFrameParams")
        return cls(np.diag(np.asarray(p.masses_kg, dtype=float)), _tridiagonal_shear_form(p.stiffnesses_N_per_m),
                   _tridiagonal_shear_form(p.damping_N_s_per_m))

    @classmethod
    def with_rayleigh_damping(cls, M, K, damping_ratio: float, modes=(1, 2),
                              names=FMU_MATRIX_NAMES) -> "BuildingMatrices":
        """The building with Rayleigh damping ``C = a0 M + a1 K`` (:func:`rayleigh_damping`).

        Parameters
        ----------
        M, K : array_like
            Mass [kg] and stiffness [N/m] matrices.
        damping_ratio : float
            Modal damping ratio of modes ``i`` and ``j`` (>= 0).
        modes : tuple of int
            ``(i, j)``, 1-based, distinct, in order of the undamped frequencies.
        names : tuple of str
            Names of M, K, C in messages.

        Returns
        -------
        BuildingMatrices
        """
        m, k, _ = check_matrices(M, K, np.zeros(np.shape(M)), names)
        return cls(m, k, rayleigh_damping(m, k, damping_ratio, modes), names)


def rayleigh_damping(M, K, damping_ratio: float, modes=(1, 2)) -> np.ndarray:
    """Rayleigh damping ``C = a0 M + a1 K`` with the ratio ``zeta`` in modes ``i`` and ``j``.

    ``a0 = 2 zeta w_i w_j / (w_i + w_j)``, ``a1 = 2 zeta / (w_i + w_j)`` (the modal damping ratio
    of mode r is then ``(a0 / w_r + a1 w_r) / 2``, equal to zeta at ``w_i`` and ``w_j``), with
    ``w`` the undamped circular frequencies of ``(M, K)`` in ascending order.

    Parameters
    ----------
    M, K : array_like
        Mass [kg] (positive definite) and stiffness [N/m] matrices.
    damping_ratio : float
        zeta, finite and >= 0.
    modes : tuple of int
        ``(i, j)``: two distinct modes in 1..N (for N = 1: ``(1, 1)``).

    Returns
    -------
    ndarray
        C [N s/m].

    Raises
    ------
    ValueError
        For a ratio < 0 or not finite, modes that are not two distinct integers in 1..N, or a
        mode of zero frequency.
    """
    m = np.asarray(M, dtype=float)
    n = m.shape[0]
    try:
        ok = math.isfinite(damping_ratio) and damping_ratio >= 0.0
    except TypeError:
        ok = False
    if not ok:
        raise ValueError(f"rayleigh_damping_ratio = {damping_ratio!r}: must be finite and >= 0")
    mo = tuple(modes) if isinstance(modes, (list, tuple)) else ()
    if (len(mo) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= n
                            for v in mo) or (mo[0] == mo[1] and n > 1)):
        raise ValueError(f"rayleigh_modes = {list(modes) if isinstance(modes, (list, tuple)) else modes!r}: must be "
                         f"two distinct mode numbers in 1..{n}")
    w = np.sqrt(np.clip(eigh(np.asarray(K, dtype=float), m, eigvals_only=True), 0.0, None))
    wi, wj = float(w[mo[0] - 1]), float(w[mo[1] - 1])
    if not (wi > 0 and wj > 0):
        raise ValueError(f"rayleigh_modes = {list(mo)}: the undamped frequencies are {wi:.6g}, {wj:.6g} rad/s; "
                         "Rayleigh damping needs two modes of nonzero frequency")
    a0 = 2.0 * damping_ratio * wi * wj / (wi + wj)
    a1 = 2.0 * damping_ratio / (wi + wj)
    c = a0 * m + a1 * np.asarray(K, dtype=float)
    return 0.5 * (c + c.T)


def dyke1996_published() -> BuildingMatrices:
    """The Dyke et al. (1996) 3-story model from its published matrices (the default benchmark).

    ``M = 98.3 I kg``, ``K = 1e5 [[12.0, -6.84, 0], [-6.84, 13.7, -6.84], [0, -6.84, 6.84]] N/m``,
    ``C = [[175, -50, 0], [-50, 100, -50], [0, -50, 50]] N s/m`` as commonly reproduced
    (DESIGN.md section 3), K22 = 13.7e5 N/m included (no shear frame has it). Undamped modes:
    5.457, 15.811, 23.638 Hz (:func:`natural_frequencies_hz`).

    Returns
    -------
    BuildingMatrices
    """
    m, c, k = dyke1996_published_matrices()
    return BuildingMatrices(m, k, c)


def default_matrices(n_stories: int = 3) -> BuildingMatrices:
    """The default building of the structure FMU for ``n_stories`` floors.

    3: :func:`dyke1996_published`; otherwise the uniform shear frame of :func:`default_params`
    written as matrices.

    Parameters
    ----------
    n_stories : int
        Floors.

    Returns
    -------
    BuildingMatrices
    """
    if n_stories == 3:
        return dyke1996_published()
    return BuildingMatrices.from_shear_frame(default_params(n_stories))


def as_matrices(p) -> BuildingMatrices:
    """``p`` as :class:`BuildingMatrices` (a ShearFrameParams is converted).

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.

    Returns
    -------
    BuildingMatrices
    """
    if isinstance(p, BuildingMatrices):
        return p
    if isinstance(p, ShearFrameParams):
        return BuildingMatrices.from_shear_frame(p)
    raise ValueError(f"p = {p!r}: must be a BuildingMatrices or a ShearFrameParams")


def mck_matrices(p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass [kg], damping [N s/m] and stiffness [N/m] matrices of eq. (8), each N x N.

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building (a shear frame: ``M = diag(m)``, C and K tridiagonal of shear-frame form).

    Returns
    -------
    tuple of ndarray
        ``(M, C, K)`` (copies).
    """
    b = as_matrices(p)
    return b.M.copy(), b.C.copy(), b.K.copy()


def force_matrix(n_stories: int) -> np.ndarray:
    """``Gamma`` (N x N): column ``j`` is ``-e_j + e_{j-1}`` (``e_0 = 0``), the damper in story j.

    Parameters
    ----------
    n_stories : int
        Floors N.

    Returns
    -------
    ndarray
    """
    g = -np.eye(n_stories)
    if n_stories > 1:
        g[np.arange(n_stories - 1), np.arange(1, n_stories)] = 1.0
    return g


def _inv_mass_times(b: BuildingMatrices, x: np.ndarray) -> np.ndarray:
    """``M^-1 x``: elementwise ``(1 / m_i) x_i.`` for a diagonal M (as the shear frame always
    did), a linear solve otherwise."""
    if b.diagonal_mass:
        inv_m = 1.0 / np.diag(b.M)
        return inv_m[:, None] * x if x.ndim == 2 else inv_m * x
    return np.linalg.solve(b.M, x)


def state_space(p) -> tuple[np.ndarray, np.ndarray]:
    """Continuous state space of eq. (8): ``s' = A s + B u``.

    State ``s = [x; x']`` (2N; m, m/s), input ``u = [xg'' (m/s^2); f_1..f_N (N)]``::

        A = [[0, I], [-M^-1 K, -M^-1 C]],   B = [[0, 0], [-1, M^-1 Gamma]]

    Column ``1 + j`` of B is the damper force of story ``j`` (:func:`force_matrix`).

    Returns
    -------
    A : ndarray, shape (2N, 2N)
    B : ndarray, shape (2N, N + 1)

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.
    """
    b = as_matrices(p)
    n = b.n_stories
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -_inv_mass_times(b, b.K)
    a[n:, n:] = -_inv_mass_times(b, b.C)
    bb = np.zeros((2 * n, n + 1))
    bb[n:, 0] = -1.0
    bb[n:, 1:] = _inv_mass_times(b, force_matrix(n))
    return a, bb


def output_matrix(p) -> np.ndarray:
    """Output map ``y = Y [x; x'; xg''; f_1..f_N]``, shape (5N, 3N + 1).

    ``y = [x_1..x_N, x'_1..x'_N, xa''_1..xa''_N, d_1..d_N, d'_1..d'_N]`` (m, m/s, m/s^2, m, m/s)
    with ``xa'' = M^-1 (Gamma f - C x' - K x)`` (the xg'' column is zero: the ground
    acceleration cancels in the absolute acceleration), ``d_i = x_i - x_{i-1}`` and
    ``d'_i = x'_i - x'_{i-1}``, ``x_0 = x'_0 = 0``.

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.

    Returns
    -------
    ndarray
    """
    b = as_matrices(p)
    n = b.n_stories
    a, bb = state_space(b)
    y = np.zeros((5 * n, 3 * n + 1))
    y[: 2 * n, : 2 * n] = np.eye(2 * n)
    y[2 * n : 3 * n, : 2 * n] = a[n:, :]
    y[2 * n : 3 * n, 2 * n + 1 :] = bb[n:, 1:]
    drift = np.eye(n)
    if n > 1:
        drift[np.arange(1, n), np.arange(n - 1)] = -1.0
    y[3 * n : 4 * n, :n] = drift
    y[4 * n :, n : 2 * n] = drift
    return y


def acceleration_matrix(p) -> np.ndarray:
    """The rows of the absolute accelerations in the output map, shape (N, 3N + 1).

    ``xa'' = A_acc [x; x'; xg''; f_1..f_N]``: rows ``2N..3N-1`` of :func:`output_matrix`
    (``[-M^-1 K, -M^-1 C, 0, M^-1 Gamma]``). The other outputs are the state itself and its
    differences (drifts), computed without a product (:class:`ShearFrame`).

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.

    Returns
    -------
    ndarray
    """
    n = as_matrices(p).n_stories
    return np.ascontiguousarray(output_matrix(p)[2 * n : 3 * n])


#: Output groups of the structure (FMU variable base names) and their units, in output order.
OUTPUT_GROUPS = (("displacement", "m"), ("velocity", "m/s"), ("absolute_acceleration", "m/s2"), ("drift", "m"),
                 ("drift_velocity", "m/s"))


def output_names(n_stories: int) -> list[str]:
    """Names of the flat output list of ``ShearFrame.outputs`` (the FMU's output names), 1-based.

    ``displacement[i]`` [m] and ``velocity[i]`` [m/s] relative to the ground,
    ``absolute_acceleration[i]`` [m/s^2], ``drift[i]`` [m], ``drift_velocity[i]`` [m/s].

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    list of str
    """
    return [f"{base}[{i}]" for base, _ in OUTPUT_GROUPS for i in range(1, n_stories + 1)]


def natural_frequencies_hz(p) -> np.ndarray:
    """Undamped natural frequencies [Hz], ascending: ``sqrt(eig(K, M)) / (2 pi)``.

    For a diagonal M computed from the symmetric matrix ``M^-1/2 K M^-1/2``, whose eigenvalues
    a symmetric solver returns to an absolute accuracy of a few eps * ||M^-1/2 K M^-1/2||;
    otherwise from the generalized symmetric problem (``scipy.linalg.eigh(K, M)``).

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.

    Returns
    -------
    ndarray
    """
    b = as_matrices(p)
    if b.diagonal_mass:
        r = 1.0 / np.sqrt(np.diag(b.M))
        w2 = np.linalg.eigvalsh(r[:, None] * b.K * r[None, :])
    else:
        w2 = eigh(b.K, b.M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2.0 * math.pi)


def _check_dt(dt_s):
    try:
        ok = math.isfinite(dt_s) and dt_s > 0.0
    except TypeError:
        ok = False
    if not ok:
        raise ValueError(f"dt_s = {dt_s!r} s: must be finite and > 0")


def _zoh(a, b, dt_s):
    n2, nu = a.shape[0], b.shape[1]
    aug = np.zeros((n2 + nu, n2 + nu))
    aug[:n2, :n2] = a
    aug[:n2, n2:] = b
    e = expm(aug * dt_s)
    return e[:n2, :n2].copy(), e[:n2, n2:].copy()


def discretize_zoh(p, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``state_space(p)`` over ``dt_s`` [s].

    ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]`` (Van Loan 1978), so that
    ``s(t + dt) = Ad s(t) + Bd u`` exactly when ``u`` is constant over the step. ``Ad`` and the
    columns of ``xg''`` and ``f_1`` come from the exponential of ``[A, B[:, :2]]`` (the
    augmented matrix of the shear frame with its one damper, so its results keep their bits);
    the columns of ``f_2..f_N`` from a second one, of ``[A, B[:, 2:]]``.

    Returns
    -------
    Ad : ndarray, shape (2N, 2N)
    Bd : ndarray, shape (2N, N + 1)

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.
    dt_s : float
        Step [s].
    """
    _check_dt(dt_s)
    a, b = state_space(p)
    ad, bd = _zoh(a, b[:, :2], dt_s)
    if b.shape[1] > 2:
        bd = np.hstack([bd, _zoh(a, b[:, 2:], dt_s)[1]])
    return ad, bd


#: Bound of the discretisation cache (:func:`_finite_discretisation`): distinct (building, step) pairs kept.
DISCRETISATION_CACHE_SIZE = 64
_DISCRETISATION_CACHE: dict = {}


def _finite_discretisation(p, dt_s: float) -> np.ndarray | None:
    """``[Ad | Bd]`` over ``dt_s`` if it and ``A``, ``B`` are all finite, else None.

    Cached (read-only arrays) by the bytes of M, K, C and ``dt_s``: the same building and step
    give the identical array (a run's structure FMU, its direct adapter and the compiled loop
    discretise once between them). At most :data:`DISCRETISATION_CACHE_SIZE` entries (the
    oldest dropped first).
    """
    _check_dt(dt_s)
    b = as_matrices(p)
    key = (b.M.tobytes(), b.K.tobytes(), b.C.tobytes(), float(dt_s))
    if key in _DISCRETISATION_CACHE:
        return _DISCRETISATION_CACHE[key]
    with np.errstate(all="ignore"):
        a, bb = state_space(b)
        if not (np.isfinite(a).all() and np.isfinite(bb).all()):
            abd = None
        else:
            ad, bd = discretize_zoh(b, dt_s)
            abd = np.ascontiguousarray(np.hstack([ad, bd]))
            if np.isfinite(abd).all():
                abd.flags.writeable = False
            else:
                abd = None
    if len(_DISCRETISATION_CACHE) >= DISCRETISATION_CACHE_SIZE:
        del _DISCRETISATION_CACHE[next(iter(_DISCRETISATION_CACHE))]
    _DISCRETISATION_CACHE[key] = abd
    return abd


def computability_error(p, dt_s: float = DEFAULT_STEP_S) -> str | None:
    """Why the building cannot be computed although its matrices keep their rules, or None.

    Valid matrices can still make the model incomputable: ``mass_matrix[1,1] = 5e-324`` makes
    ``M^-1`` infinite, ``stiffness_matrix[1,1] = 1e308`` overflows the matrix exponential of the
    discretisation (scipy returns NaN). The building is computable when the continuous matrices
    and the zero-order-hold matrices over ``dt_s`` are finite. The entry to blame is found by
    putting each entry (with its mirror entry) back to its default in turn (the defaults of
    :func:`default_matrices` are computable): the first that makes the building computable is
    named; if none does alone, every entry that differs from its default is named.

    Parameters
    ----------
    p : BuildingMatrices or ShearFrameParams
        The building.
    dt_s : float
        The step the discretisation is checked for [s] (default: the FMUs' default step).

    Returns
    -------
    str or None
        ``"<name>[i,j] = <value> <unit>: must keep the structure's discretised matrices finite
        (...)"``, one line, or None when the building is computable.
    """
    b = as_matrices(p)
    if _finite_discretisation(b, dt_s) is not None:
        return None
    defaults = default_matrices(b.n_stories)
    rule = f"must keep the structure's discretised matrices (zero-order hold over {dt_s!r} s) finite"
    changed = []
    mats = [b.M, b.K, b.C]
    base = [defaults.M, defaults.K, defaults.C]
    n = b.n_stories
    for which in range(3):
        name, unit = b.names[which], MATRIX_UNITS[which]
        for i in range(n):
            for j in range(i, n):
                value, default = float(mats[which][i, j]), float(base[which][i, j])
                if value == default and mats[which][j, i] == base[which][j, i]:
                    continue
                changed.append(f"{name}[{i + 1},{j + 1}] = {value!r} {unit}")
                trial = [m.copy() for m in mats]
                trial[which][i, j] = default
                trial[which][j, i] = base[which][j, i]
                try:
                    candidate = BuildingMatrices(*trial, names=b.names)
                except ValueError:
                    continue
                if _finite_discretisation(candidate, dt_s) is not None:
                    return (f"{name}[{i + 1},{j + 1}] = {value!r} {unit}: {rule} (they are not with this value; "
                            f"they are with the default {default!r} {unit})")
    return f"{', '.join(changed)}: {rule} (they are not with these values together)"


class ShearFrame:
    """Time-stepping N-floor linear building (eq. 8) with an exact zero-order-hold update.

    The name is historical: any :class:`BuildingMatrices` is accepted (a ShearFrameParams is
    converted).

    Parameters
    ----------
    params : BuildingMatrices or ShearFrameParams
        The building.
    dt_s : float, optional
        If given, the discrete matrices for this step size [s] are computed now.

    Raises
    ------
    ValueError
        If the building is not computable (:func:`computability_error`, checked for ``dt_s``
        or, without it, the default step), naming the entry to blame.

    Notes
    -----
    The state is ``s = [x; x']`` (m, m/s) relative to the ground, zero initially. One step is
    one fused mat-vec ``s+ = [Ad | Bd] [s; xg''; f_1..f_m]``. Of the outputs only the absolute
    accelerations need a product, ``xa'' = A_acc [s; xg''; f_1..f_m]``
    (:func:`acceleration_matrix`, N rows); the displacements and velocities are the state,
    the drifts and drift velocities its differences ``x_i - x_i-1`` (one subtraction each, what
    a row of +-1 and zeros of the whole output map gives). ``m`` is the highest story whose
    force is nonzero (at least 1): the columns of the stories above, whose forces are 0, are
    left out of the products. A loop that multiplies the same prefixes of columns with the same
    BLAS function (the compiled backend's) computes the same bits. ``[Ad | Bd]`` is cached per
    step size in a dict keyed by ``dt_s`` (with its column prefixes): computed once per
    distinct step size, never per step (and shared between frames of the same building through
    the bounded module cache of the discretisation). The per-frame cache is not bounded (a
    master that passes a different dt every step would fill it). A step whose new state or
    outputs would not be finite is refused (ValueError naming the variable and the cause), the
    state unchanged.
    """

    def __init__(self, params, dt_s: float | None = None):
        if not isinstance(params, (BuildingMatrices, ShearFrameParams)):
            raise ValueError(f"params = {params!r}: must be a BuildingMatrices or a ShearFrameParams")
        matrices = as_matrices(params)
        dt_check = DEFAULT_STEP_S if dt_s is None else dt_s
        abd = _finite_discretisation(matrices, dt_check)  # validates dt_s
        if abd is None:
            raise ValueError(computability_error(matrices, dt_check))
        self.params = params
        self.matrices = matrices
        n = matrices.n_stories
        self._n = n
        self._n2 = 2 * n
        # Work vector z = [x; x'; xg''; f_1..f_N]; the state is the view z[:2N].
        self._z = np.zeros(3 * n + 1)
        self._s = self._z[: 2 * n]
        self._f = self._z[2 * n + 1 :]
        self._tmp = np.zeros(2 * n)
        self._y = np.zeros(5 * n)
        self._y_acc = self._y[2 * n : 3 * n]
        self._y_drift = self._y[3 * n + 1 : 4 * n]
        self._y_drift_v = self._y[4 * n + 1 :]
        acc = acceleration_matrix(matrices)
        self._acc = [np.ascontiguousarray(acc[:, : 2 * n + 1 + m]) for m in range(1, n + 1)]
        self._abd_cache: dict[float, list] = {float(dt_check): self._prefixes(abd)}
        x_view = self._z[:n].view()
        v_view = self._z[n : 2 * n].view()
        x_view.flags.writeable = False
        v_view.flags.writeable = False
        self._x_view = x_view
        self._v_view = v_view
        self._y_names = output_names(n)
        self._y_units = [unit for _, unit in OUTPUT_GROUPS for _ in range(n)]

    def _prefixes(self, abd):
        """``[Ad | Bd]`` restricted to the columns of ``[s; xg''; f_1..f_m]``, m = 1..N."""
        n2 = self._n2
        return [np.ascontiguousarray(abd[:, : n2 + 1 + m]) for m in range(1, self._n + 1)]

    @property
    def n_stories(self) -> int:
        """Number of stories N."""
        return self._n

    @property
    def displacement_m(self) -> np.ndarray:
        """Floor displacements relative to the ground [m] (read-only view of the state)."""
        return self._x_view

    @property
    def velocity_m(self) -> np.ndarray:
        """Floor velocities relative to the ground [m/s] (read-only view of the state)."""
        return self._v_view

    def _abd(self, dt_s):
        abd = self._abd_cache.get(dt_s)
        if abd is None:
            full = _finite_discretisation(self.matrices, dt_s)  # validates dt_s
            if full is None:
                raise ValueError(f"step size = {dt_s!r} s: the structure's discretised matrices for this step are "
                                 "not finite (step rejected, state unchanged)")
            abd = self._prefixes(full)
            self._abd_cache[float(dt_s)] = abd
        return abd

    def _outputs_at(self, m: int) -> None:
        """``self._y`` = the outputs at the state and forces of the work vector (see Notes)."""
        n, n2 = self._n, self._n2
        z, y = self._z, self._y
        y[:n2] = z[:n2]
        np.dot(self._acc[m - 1], z[: n2 + 1 + m], out=self._y_acc)
        y[3 * n] = z[0]
        np.subtract(z[1:n], z[: n - 1], out=self._y_drift)
        y[4 * n] = z[n]
        np.subtract(z[n + 1 : n2], z[n : n2 - 1], out=self._y_drift_v)

    def nonfinite_message(self, index: int, value: float) -> str:
        """The message of a step refused because its new state or outputs are not finite.

        Parameters
        ----------
        index : int
            0-based index of the first non-finite value in ``[x; x'; xa''; d; d']`` (the
            outputs of :meth:`outputs`, which begin with the state).
        value : float
            That value.

        Returns
        -------
        str
            One line naming the FMU variable, the value and the cause.
        """
        return (f"{self._y_names[index]} = {value!r} {self._y_units[index]} after the step: not finite; the "
                "inputs drive the frame out of the finite range (step rejected, state unchanged)")

    def discrete_matrices(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the cached ``(Ad, Bd)`` for ``dt_s`` (computed on first use).

        Parameters
        ----------
        dt_s : float
            Step [s].

        Returns
        -------
        tuple of ndarray
            ``(Ad, Bd)``, Bd with the N + 1 columns of ``[xg''; f_1..f_N]``.
        """
        abd = self._abd(dt_s)[-1]
        return abd[:, : self._n2].copy(), abd[:, self._n2 :].copy()

    def _set_forces(self, forces) -> int:
        """Write the story forces into the work vector; return m, the highest story with a
        nonzero force (at least 1). A number is the force of story 1 (the others 0)."""
        f = self._f
        if isinstance(forces, (float, int)) and not isinstance(forces, bool):
            if not math.isfinite(forces):
                raise ValueError(f"damper_force[1] = {forces!r} N: must be finite")
            f[:] = 0.0
            f[0] = forces
            return 1
        values = list(forces)
        if len(values) != self._n:
            raise ValueError(f"len(damper_forces) = {len(values)}: must be n_stories = {self._n} (one force per "
                             "story, 0 where there is no damper)")
        if not math.isfinite(sum(values)):  # finite entries have a finite sum unless it overflows
            for j, value in enumerate(values):
                if not math.isfinite(value):
                    raise ValueError(f"damper_force[{j + 1}] = {value!r} N: must be finite")
        f[:] = values
        m = self._n
        while m > 1 and values[m - 1] == 0.0:
            m -= 1
        return m

    def step(self, ground_accel_m_per_s2, damper_forces_N, dt_s) -> None:
        """Advance the state by ``dt_s`` [s], the inputs held constant: exact update.

        ``s+ = Ad s + Bd [xg''; f_1..f_N]`` (``discretize_zoh``), ``xg''`` [m/s^2], ``f_j`` [N].

        Parameters
        ----------
        ground_accel_m_per_s2 : float
            Ground acceleration [m/s^2].
        damper_forces_N : sequence of float or float
            The damper force of every story (N values, 0 where there is no damper) [N]; a
            single number is the force in story 1 (the others 0).
        dt_s : float
            Step [s].

        Raises
        ------
        ValueError
            For a non-finite input, ``dt_s`` non-finite or <= 0, discretised matrices for
            ``dt_s`` that are not finite, or a new state or new outputs (with these forces)
            that would not be finite (:meth:`nonfinite_message`); the state is unchanged.
        """
        if not math.isfinite(ground_accel_m_per_s2):
            raise ValueError(
                f"ground_accel_m_per_s2 = {ground_accel_m_per_s2!r} m/s^2: must be finite"
            )
        before_f = self._f.copy()
        try:
            m = self._set_forces(damper_forces_N)
            abd = self._abd_cache.get(dt_s)
            if abd is None:
                abd = self._abd(dt_s)
        except ValueError:
            self._f[:] = before_f
            raise
        z = self._z
        z[self._n2] = ground_accel_m_per_s2
        k = self._n2 + 1 + m
        tmp = self._tmp
        with np.errstate(all="ignore"):
            np.dot(abd[m - 1], z[:k], out=tmp)
            finite_state = np.isfinite(tmp).all()
            if finite_state:
                before = self._s.copy()
                self._s[:] = tmp
                self._outputs_at(m)
                if np.isfinite(self._y).all():
                    return
                self._s[:] = before
                values = self._y
            else:
                values = tmp
        j = int(np.flatnonzero(~np.isfinite(values))[0])
        raise ValueError(self.nonfinite_message(j, float(values[j])))

    def _output_array(self, damper_forces_N):
        m = self._set_forces(damper_forces_N)  # the xg'' column of the output map is zero
        self._outputs_at(m)
        return self._y

    def outputs(self, damper_forces_N) -> list[float]:
        """Flat list ``[x_1..x_N, v_1..v_N, a_1..a_N, d_1..d_N, d'_1..d'_N]`` of Python floats.

        Displacement [m] and velocity [m/s] relative to the ground, absolute acceleration
        [m/s^2] ``M^-1 (Gamma f - C x' - K x)`` at the current state with the damper forces
        ``damper_forces_N`` [N] (direct feedthrough), drift [m], drift velocity [m/s].
        Names: ``output_names(N)``.

        Parameters
        ----------
        damper_forces_N : sequence of float or float
            The force of every story [N] (a number: story 1's), as for :meth:`step`.

        Returns
        -------
        list of float
        """
        return self._output_array(damper_forces_N).tolist()

    def absolute_acceleration_m_per_s2(self, damper_forces_N) -> np.ndarray:
        """Absolute floor accelerations ``x'' + xg'' = M^-1 (Gamma f - C x' - K x)`` [m/s^2].

        Parameters
        ----------
        damper_forces_N : sequence of float or float
            The force of every story [N] (a number: story 1's), as for :meth:`step`.

        Returns
        -------
        ndarray
        """
        n = self._n
        return self._output_array(damper_forces_N)[2 * n : 3 * n].copy()

    def drift_m(self) -> np.ndarray:
        """Inter-story drifts ``x_i - x_{i-1}``, ``x_0 = 0`` [m].

        Returns
        -------
        ndarray
        """
        x = self._z[: self._n]
        return np.diff(x, prepend=0.0)

    def get_state(self) -> tuple[float, ...]:
        """State ``(x_1..x_N, v_1..v_N)`` as Python floats (exact copy).

        Returns
        -------
        tuple of float
        """
        return tuple(self._s.tolist())

    def set_state(self, state) -> None:
        """Restore a state from ``get_state`` (2N finite numbers); bit-for-bit.

        Parameters
        ----------
        state : sequence of float
            What :meth:`get_state` returned.
        """
        values = _as_float_tuple("state", state)
        if len(values) != self._n2:
            raise ValueError(f"len(state) = {len(values)}: must be 2 * n_stories = {self._n2}")
        for i, value in enumerate(values, start=1):
            if not math.isfinite(value):
                raise ValueError(f"state[{i}] = {value!r}: must be finite")
        self._s[:] = values

    def reset(self) -> None:
        """Zero state (the initial state)."""
        self._z[:] = 0.0
