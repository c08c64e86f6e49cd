"""M, K and C of an openseespy model, condensed onto its floor lateral degrees of freedom.

A structural engineer's building model in OpenSees (openseespy) has many degrees of freedom:
translations and rotations of every node. The co-simulation takes the N floor lateral degrees of
freedom. :func:`floor_matrices` takes the model in the current openseespy domain and returns
them (docs/buildings.md, "Bring your own building"):

1. **Assembly.** A zero-length transient step with the ``GimmeMCK`` integrator, the
   ``FullGeneral`` system, the ``Plain`` numberer and the ``Transformation`` constraint handler
   (so ``equalDOF`` / ``rigidDiaphragm`` ties are exact and add no equations), once for each of
   M, C and K; ``printA`` returns each assembled matrix. The step does not move the model
   (the trial displacements stay zero, the time stays where it was); the analysis is wiped
   afterwards.
2. **Floor degrees of freedom.** One node per floor (bottom to top) and a direction (``dof``,
   1 = horizontal): their equation numbers (``nodeDOFs``). A floor's other nodes share the
   equation when they are tied to it (``equalDOF``, ``rigidDiaphragm``).
3. **Static (Guyan) condensation** of every other equation onto the floors
   (:func:`cosim.buildings.matrices.condense`): ``K_c = K_ff - K_fo K_oo^-1 K_of`` is the exact
   static stiffness at the floors; M and C are projected with the same transformation. This is
   exact for the dynamics when the condensed equations carry no mass and no damping: the usual
   model with lumped floor masses, and the shipped buildings. Mass on the other degrees of
   freedom (rotational, vertical, a basement level) is carried over as Guyan's approximation,
   and :attr:`OpenSeesFloorMatrices.mass_outside_floors` says how much of the model's
   translational mass was there.
4. **Damping.** C is the model's own damping matrix (``rayleigh`` with its ``alphaM`` and
   ``betaK``, ``betaKinit``, ``betaKcomm``; also region or element damping), projected as M is.
   For ``rayleigh alphaM betaK 0 0`` on the whole model this is exactly
   ``alphaM M_c + betaK K_c`` (the projection is linear), the same Rayleigh damping on the
   condensed matrices. The model's modal ratios at the floors are those of the condensed model;
   OpenSees' own damping of the massless degrees of freedom (stiffness-proportional damping
   acting on rotations) has no counterpart in the condensed model: it is what the projection
   leaves out.

openseespy is an optional dependency (``pip install 'mr-cosim[opensees]'``), imported only when
a function here is called.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from cosim.buildings.matrices import FloorMatrices, condense

__all__ = [
    "OpenSeesFloorMatrices",
    "OpenSeesScriptModel",
    "assembled_matrices",
    "floor_equations",
    "floor_matrices",
    "model_frequencies_hz",
    "openseespy",
    "script_model",
]

_MISSING = "openseespy is not installed: pip install 'mr-cosim[opensees]' (the optional extra 'opensees')"


def openseespy():
    """The ``openseespy.opensees`` module, imported on first use.

    Returns
    -------
    module
        ``openseespy.opensees``.

    Raises
    ------
    ImportError
        One line naming the optional extra ``opensees`` when openseespy is missing or does not load.
    """
    try:
        import openseespy.opensees as ops
    except (ImportError, RuntimeError) as exc:  # openseespy raises RuntimeError when its library fails
        raise ImportError(f"{_MISSING} ({exc})") from None
    return ops


@dataclass(frozen=True)
class OpenSeesFloorMatrices:
    """The floor matrices of an OpenSees model and where they came from.

    Parameters
    ----------
    matrices : FloorMatrices
        M [kg], K [N/m], C [N.s/m] of the floor degrees of freedom (checked).
    equations : tuple
        The model's equation number of each floor (0-based, bottom to top).
    n_equations : int
        The number of equations of the whole model.
    mass_outside_floors : float
        Of the model's nodal mass in direction ``dof`` on free degrees of freedom, the fraction
        not on a floor's equation (a tied node's mass is its floor's): 0 when the condensation
        is exact for the mass.
    """

    matrices: FloorMatrices
    equations: tuple
    n_equations: int
    mass_outside_floors: float


def assembled_matrices() -> tuple:
    """The assembled M, C and K of the model in the current openseespy domain.

    A zero-length transient step with the ``GimmeMCK`` integrator for each matrix (``FullGeneral``
    system, ``Plain`` numberer, ``Transformation`` constraints, ``Linear`` algorithm); the
    analysis is wiped afterwards. OpenSees may print that the solve of a singular M or C failed
    (a model with massless rotations): the matrix has been assembled before that, and is used.

    Returns
    -------
    tuple
        ``(M, C, K, equations)``: dense float arrays n x n in the model's equation numbering,
        and a dict node tag -> the equation numbers of its degrees of freedom (0-based; -1:
        fixed), as OpenSees' ``nodeDOFs`` gives them (for a node constrained to another they are
        not in the order of its degrees of freedom: :func:`floor_equations` refuses such nodes).
    """
    ops = openseespy()
    out = []
    equations = {}
    for factors in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
        ops.wipeAnalysis()
        ops.system("FullGeneral")
        ops.numberer("Plain")
        ops.constraints("Transformation")
        ops.algorithm("Linear")
        ops.integrator("GimmeMCK", *factors)
        ops.analysis("Transient")
        # the step assembles the matrix, then solves with it: a singular M or C (massless
        # rotations) makes the solve fail, which is harmless here (no state is committed); a
        # broken K shows in the condensation's check instead
        ops.analyze(1, 0.0)
        n = ops.systemSize()
        out.append(np.array(ops.printA("-ret"), dtype=float).reshape(n, n))
        if not equations:
            equations = {int(t): [int(e) for e in ops.nodeDOFs(t)] for t in ops.getNodeTags()}
    ops.wipeAnalysis()
    return (*out, equations)


def _tied_nodes(ops) -> dict:
    """Constrained node -> its retained node, over the model's multi-point constraints."""
    tied = {}
    for retained in ops.getRetainedNodes():
        for constrained in ops.getConstrainedNodes(retained):
            tied[int(constrained)] = int(retained)
    return tied


def floor_equations(equations: dict, floor_nodes: Sequence[int], dof: int = 1) -> tuple:
    """The equation number of each floor's lateral degree of freedom.

    Parameters
    ----------
    equations : dict
        Node tag -> equation numbers of its degrees of freedom (from :func:`assembled_matrices`).
    floor_nodes : sequence of int
        One node tag per floor, bottom to top: a floor's retained node when its nodes are tied
        (``equalDOF`` / ``rigidDiaphragm``), never a constrained one.
    dof : int
        The node's degree of freedom of the floor's lateral motion (1-based; 1 = x).

    Returns
    -------
    tuple
        0-based equation numbers, bottom to top.

    Raises
    ------
    ValueError
        A node that does not exist, a node constrained to another (name the retained one), a
        degree of freedom that is fixed (no equation), or a floor given twice.
    """
    tied = _tied_nodes(openseespy())
    eqs = []
    for k, tag in enumerate(floor_nodes, start=1):
        tag = int(tag)
        if tag not in equations:
            raise ValueError(f"floor_nodes[{k}] = {tag}: no such node in the model")
        if tag in tied:
            raise ValueError(f"floor_nodes[{k}] = {tag}: it is constrained to node {tied[tag]} "
                             "(equalDOF / rigidDiaphragm): give the retained node")
        numbers = equations[tag]
        if not 1 <= dof <= len(numbers):
            raise ValueError(f"dof = {dof}: node {tag} has {len(numbers)} degrees of freedom")
        eq = int(numbers[dof - 1])
        if eq < 0:
            raise ValueError(f"floor_nodes[{k}] = {tag}: its degree of freedom {dof} is fixed (no equation)")
        if eq in eqs:
            raise ValueError(f"floor_nodes[{k}] = {tag}: the floor of floor_nodes[{eqs.index(eq) + 1}]")
        eqs.append(eq)
    return tuple(eqs)


def floor_matrices(floor_nodes: Sequence[int], dof: int = 1) -> OpenSeesFloorMatrices:
    """M, K and C of the current openseespy model, condensed onto its floor lateral DOFs.

    See the module docstring for the method (assembly, floor equations, static condensation,
    damping) and when it is exact.

    Parameters
    ----------
    floor_nodes : sequence of int
        One node tag per floor, bottom to top.
    dof : int
        The nodes' degree of freedom of the lateral motion (1-based; 1 = x).

    Returns
    -------
    OpenSeesFloorMatrices
        The checked floor matrices and their provenance.
    """
    if len(floor_nodes) == 0:
        raise ValueError("floor_nodes: empty; give one node tag per floor, bottom to top")
    M, C, K, equations = assembled_matrices()
    eqs = floor_equations(equations, floor_nodes, dof)
    Kc, Mc, Cc = condense(K, eqs, M=M, C=C)
    ops = openseespy()
    tied = _tied_nodes(ops)
    # the nodal masses in direction dof that move (not on a fixed degree of freedom; a tied node's
    # mass is its retained node's), against what the floors' equations carry
    total = 0.0
    for tag, numbers in equations.items():
        if tag in tied or (dof <= len(numbers) and numbers[dof - 1] >= 0):
            total += float(ops.nodeMass(tag, dof))
    on_floors = float(sum(M[e, e] for e in eqs))
    outside = max(total - on_floors, 0.0) / total if total > 0 else 0.0
    return OpenSeesFloorMatrices(FloorMatrices(Mc, Kc, Cc), eqs, int(K.shape[0]), outside)


def model_frequencies_hz(n_modes: int) -> np.ndarray:
    """The lowest natural frequencies of the whole openseespy model, by OpenSees' ``eigen``.

    The ``-fullGenLapack`` solver (it accepts the singular mass matrix of a model whose
    rotations carry no mass); the analysis is wiped before and after.

    Parameters
    ----------
    n_modes : int
        How many.

    Returns
    -------
    numpy.ndarray
        ``sqrt(lambda) / (2 pi)`` [Hz], ascending.
    """
    ops = openseespy()
    ops.wipeAnalysis()
    lam = ops.eigen("-fullGenLapack", int(n_modes))
    ops.wipeAnalysis()
    return np.sqrt(np.asarray(lam, dtype=float)) / (2.0 * np.pi)


@dataclass(frozen=True)
class OpenSeesScriptModel:
    """What the co-simulation needs to know of a model script before it runs it.

    Parameters
    ----------
    matrices : FloorMatrices
        M, K, C of the floors, the model's initial (elastic) state: the controllers' nominal
        model and the metrics' floor masses. K and C condensed onto the floors
        (:func:`floor_matrices`); M the floors' lumped masses (the script's ``FLOOR_MASSES``, or
        the floor nodes' own), the mass each floor has in the co-simulation (a model's vertical
        or rotational masses would otherwise leave small off-diagonal terms in a condensed M,
        which a controller's model of lumped floors does not take).
    floor_nodes : tuple
        The script's ``FLOOR_NODES``.
    yield_drift_m : tuple or None
        The script's ``YIELD_DRIFT_M`` (the yield drift of each story [m], for the ductility
        criteria), None where it gives none.
    """

    matrices: FloorMatrices
    floor_nodes: tuple
    yield_drift_m: Optional[tuple]


def script_model(script, n_stories: Optional[int] = None, parameters=None) -> OpenSeesScriptModel:
    """Run a model script (docs/opensees.md) once and read its floor model; the domain is wiped after.

    Cached by the script's path, size and modification time and the parameters: a study checks
    one scenario many times.

    Parameters
    ----------
    script : str or Path
        The openseespy model script.
    n_stories : int, optional
        The number of floors the script must have.
    parameters : mapping, optional
        The script's ``PARAMETERS`` (name -> a number or a sequence of numbers); each must be
        read by the script.

    Returns
    -------
    OpenSeesScriptModel

    Raises
    ------
    ValueError
        One line naming the script: the script raises, breaks the convention, has another number
        of floors, or a bad ``YIELD_DRIFT_M``, or does not read a parameter; or another OpenSees
        model is open in this process.
    ImportError
        openseespy is missing (the message names the extra).
    """
    from pathlib import Path

    path = Path(script).resolve()
    try:
        stat = path.stat()
    except OSError:
        raise ValueError(f"{path}: no such OpenSees model script") from None
    frozen = tuple(sorted((str(k), tuple(v) if isinstance(v, (list, tuple)) else v)
                          for k, v in dict(parameters or {}).items()))
    return _script_model(str(path), stat.st_size, stat.st_mtime_ns, n_stories, frozen)


@functools.lru_cache(maxsize=32)
def _script_model(path: str, _size: int, _mtime: int, n_stories: Optional[int], parameters: tuple) -> OpenSeesScriptModel:
    from fmus.structure import opensees_frame as osf

    try:
        frame = osf.OpenSeesFrame(path, n_stories=n_stories, parameters=dict(parameters))
    except ModuleNotFoundError as exc:
        raise ImportError(str(exc)) from None
    except RuntimeError as exc:  # another model open in this process
        raise ValueError(str(exc)) from None
    try:
        fm = floor_matrices(frame.floor_nodes, frame.lateral_dof)
        given = frame.script_names.get("YIELD_DRIFT_M")
        yield_drift = None
        if given is not None:
            try:
                yield_drift = tuple(float(v) for v in given)
            except (TypeError, ValueError):
                yield_drift = ()
            if len(yield_drift) != frame.n_stories or not all(math.isfinite(v) and v > 0 for v in yield_drift):
                raise ValueError(f"{path}: YIELD_DRIFT_M = {given!r}: must be {frame.n_stories} finite values > 0 "
                                 "(the yield drift of each story [m])")
        lumped = FloorMatrices(np.diag(frame.floor_masses_kg), fm.matrices.K, fm.matrices.C)
        return OpenSeesScriptModel(lumped, tuple(frame.floor_nodes), yield_drift)
    finally:
        frame.close()
