"""A user's OpenSees model as the structure: the physics behind the OpenSeesStructure FMU.

No pythonfmu here: :class:`OpenSeesFrame` runs an openseespy model script and advances it one
communication step at a time, with the same inputs and outputs as the linear structure FMU
(``ShearFrame``, issue 23 names), so that dampers, controllers and the master need no change.

The script convention (docs/opensees.md)
----------------------------------------
The script is an ordinary openseespy script (it imports ``openseespy.opensees`` itself and builds
the model at module level, in a freshly wiped domain). When it has run, its module-level names
say how the model meets the co-simulation:

``FLOOR_NODES`` (required)
    the floor nodes, bottom to top, one per floor: the outputs ``displacement[i]`` ... are those
    nodes' responses in the lateral DOF. N = ``len(FLOOR_NODES)``.
``LATERAL_DOF`` (optional, default 1)
    the lateral degree of freedom of the floor nodes (the direction of the ground motion).
``DAMPER_NODES`` (optional)
    ``{story: (node_below, node_above)}``: between which nodes the damper of that story acts;
    ``node_below`` is ``None`` for a damper against the ground. Default for every story j:
    ``(FLOOR_NODES[j - 2], FLOOR_NODES[j - 1])`` (``None`` for j = 1). The damper force f_j of
    input ``damper_force[j]`` is positive when it resists a positive drift velocity of story j:
    ``node_above`` gets the nodal load -f_j and ``node_below`` +f_j.
``FLOOR_MASSES`` (optional, kg)
    the mass that the damper loads on each floor accelerate (for the outputs' direct
    feedthrough, below); default the floor node's own mass in the lateral DOF (``nodeMass``).
    A floor made of several nodes tied by ``equalDOF`` gives its whole mass here.
``setup_analysis(ops)`` (optional)
    a function that sets the transient analysis (``constraints`` ... ``integrator``,
    ``analysis('Transient')``). Default: Transformation constraints, RCM numberer, BandGeneral
    system, NormDispIncr 1e-10 with at most 50 iterations, Newton, Newmark average acceleration
    (gamma = 1/2, beta = 1/4).

The script may read ``PARAMETERS`` (a dict, empty unless the caller gives one) to vary the model.
A parameter given that the script does not read (by ``PARAMETERS[name]``, ``.get(name)``, ``in``
or by going over its keys) is refused: a misspelt name would otherwise change nothing.
Anything the script did before (a gravity analysis, ``loadConst``) is kept; its analysis objects
are replaced by ``setup_analysis``.

Each step
---------
The ground acceleration and the damper forces are held over the step. Two load patterns are made
once: a ``UniformExcitation`` pattern in the lateral DOF (a ``Constant`` series of factor 1) and
a ``Plain`` pattern with one nodal load per damper node; each step sets their values through
OpenSees parameters (the pattern's ``factor``, each node's ``loadAtNode``; ``updateParameter``),
which leaves the domain as it is, so the analysis is not set up again.
Held inputs make the acceleration jump at t_k; Newmark must start from the acceleration of the
loads it integrates rather than of the previous step's (without this, a rough damper force is
seen about half a step late, and the closed loop moves by a few per cent from the exact ZOH
solution). With the default analysis (Newmark average acceleration) the jump is carried by loads
(:meth:`OpenSeesFrame._advance_carrying_jump`, exact for it); with a script's own
``setup_analysis`` the committed accelerations are moved instead (``setNodeAccel`` and
``domainChange``; every mass in the lateral DOF by ``-dxg''``, a floor by ``(Gamma df)_i / m_i``)
and the model advanced by ``analyze(substeps, h / substeps)``. Relative displacements and
velocities are OpenSees' (UniformExcitation works relative to the ground); the absolute
acceleration is the relative one plus the ground acceleration of the last step.

Direct feedthrough: like ShearFrame, ``absolute_acceleration[i]`` is that of the current state
with the damper forces currently set. The state is committed, so only the applied loads change:
``a_i = a_i,committed + (Gamma (f - f_committed))_i / m_i`` (exact for a floor's lumped mass).

Limits: openseespy keeps one model per process, so a second live :class:`OpenSeesFrame` is
refused (:meth:`OpenSeesFrame.close` releases the model). There is no state get/set. A step
that does not converge raises :class:`OpenSeesStepError` with the time and OpenSees' own
messages (OpenSees' log is redirected to a temporary file while a frame is open).
"""

from __future__ import annotations

import math
import os
import runpy
import tempfile
import traceback
import weakref
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

__all__ = ["OpenSeesFrame", "OpenSeesParameterError", "OpenSeesScriptError", "OpenSeesStepError", "import_opensees", "output_names",
           "EXTRA_HINT"]

#: how to get openseespy (the project's optional extra)
EXTRA_HINT = "pip install 'mr-cosim[opensees]'"

# pattern, time-series and parameter tags of the unit's loads: far above what a model script uses
_GROUND_TAG = 917_001
_LOAD_TAG = 917_002
_PARAMETER_TAG = 917_001  # the ground's factor; the damper nodes' loads follow
_OWNER_ATTR = "_mr_cosim_owner"  # on the openseespy module: shared by every copy of this module


class OpenSeesScriptError(ValueError):
    """The model script raised, or breaks the convention (the message names the file)."""


class OpenSeesParameterError(OpenSeesScriptError):
    """A parameter given in ``PARAMETERS`` that the script does not read.

    Parameters
    ----------
    message : str
        The one-line message (names the file).
    name : str
        The parameter.
    reads : list of str
        The names the script reads.
    """

    def __init__(self, message: str, name: str, reads: list):
        super().__init__(message)
        self.name = name
        self.reads = reads


class OpenSeesStepError(RuntimeError):
    """A step that OpenSees could not complete (the message has the time and OpenSees' text)."""


class _ReadParameters(dict):
    """The script's ``PARAMETERS``: a dict that records the names the script reads."""

    def __init__(self, values):
        super().__init__(values)
        self.read = set()

    def __getitem__(self, name):
        self.read.add(name)
        return super().__getitem__(name)

    def get(self, name, default=None):
        self.read.add(name)
        return super().get(name, default)

    def __contains__(self, name):
        self.read.add(name)
        return super().__contains__(name)

    def __iter__(self):
        self.read.update(super().keys())
        return super().__iter__()

    def keys(self):
        self.read.update(super().keys())
        return super().keys()

    def items(self):
        self.read.update(super().keys())
        return super().items()


def import_opensees():
    """The ``openseespy.opensees`` module, or a one-line error naming the extra.

    Returns
    -------
    module
        ``openseespy.opensees``.

    Raises
    ------
    ModuleNotFoundError
        When openseespy is not installed.
    """
    try:
        import openseespy.opensees as ops
    except ImportError:  # the message below is the whole story
        raise ModuleNotFoundError(f"the OpenSees structure needs openseespy, which is not installed: {EXTRA_HINT}") \
            from None
    return ops


def output_names(n_stories: int) -> list[str]:
    """The outputs in order: displacement, velocity, absolute_acceleration, drift, drift_velocity.

    Parameters
    ----------
    n_stories : int
        Floors.

    Returns
    -------
    list of str
    """
    return [f"{group}[{i}]" for group in ("displacement", "velocity", "absolute_acceleration", "drift",
                                          "drift_velocity") for i in range(1, n_stories + 1)]


def _script_line(exc: BaseException, script: Path) -> Optional[int]:
    """The line of ``script`` where ``exc`` was raised (its innermost frame in the script)."""
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if Path(frame.filename).resolve() == script:
            line = frame.lineno
    return line


class OpenSeesFrame:
    """An openseespy model script stepped as the co-simulation's structure.

    Parameters
    ----------
    script : str or Path
        The model script (the convention of this module's docstring).
    substeps : int
        Analysis steps per communication step (>= 1).
    parameters : mapping, optional
        Given to the script as ``PARAMETERS``.
    n_stories : int, optional
        If given, the number of floors the script must have (an FMU's N fixed at build time).

    Raises
    ------
    RuntimeError
        When another OpenSeesFrame is open in this process.
    OpenSeesScriptError
        When the script raises or breaks the convention.
    """

    def __init__(self, script, substeps: int = 1, parameters: Optional[Mapping] = None,
                 n_stories: Optional[int] = None):
        ops = import_opensees()
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps = {substeps!r}: must be an integer >= 1")
        owner = getattr(ops, _OWNER_ATTR, None)
        other = owner() if owner is not None else None
        if other is not None and not other.closed:
            raise RuntimeError(f"an OpenSees structure ({other.script.name}) is already open in this process: "
                               "openseespy keeps one model per process, so a second one is refused (close the "
                               "first, or run it in another process)")
        self.ops = ops
        self.script = Path(script).resolve()
        self.substeps = substeps
        self.closed = False
        self.failure = ""
        if not self.script.is_file():
            raise OpenSeesScriptError(f"{self.script}: no such OpenSees model script")
        setattr(ops, _OWNER_ATTR, weakref.ref(self))
        # the log stays open: its end (lseek) is where a step's messages start
        self._log_fd, self._log_path = tempfile.mkstemp(prefix="mr_cosim_opensees_", suffix=".log")
        try:
            self._load(dict(parameters or {}), n_stories)
        except BaseException:
            self.close()
            raise
        self.time_s = 0.0

    # -- building -----------------------------------------------------------------------------
    def _fail(self, rule: str) -> OpenSeesScriptError:
        return OpenSeesScriptError(f"{self.script}: {rule}")

    def _load(self, parameters: dict, n_stories: Optional[int]) -> None:
        ops = self.ops
        ops.wipe()
        ops.logFile(self._log_path, "-noEcho")
        given = _ReadParameters(parameters)
        try:
            names = runpy.run_path(str(self.script), init_globals={"PARAMETERS": given})
        except SystemExit as exc:
            raise self._fail(f"the script exited (SystemExit {exc.code!r})") from None
        except Exception as exc:
            line = _script_line(exc, self.script)
            where = f"line {line}: " if line is not None else ""
            text = str(exc).strip() or type(exc).__name__
            raise self._fail(f"{where}the script raised {type(exc).__name__}: {text}{self._new_log()}") from None
        unread = sorted(set(parameters) - given.read)
        if unread:
            reads = sorted(given.read)
            raise OpenSeesParameterError(f"{self.script}: PARAMETERS {unread[0]!r} = {parameters[unread[0]]!r}: the "
                                         f"script does not read it (it reads {reads or 'none'})", unread[0], reads)
        existing = set(ops.getNodeTags())
        floors = names.get("FLOOR_NODES")
        if floors is None:
            raise self._fail("defines no FLOOR_NODES (the floor nodes, bottom to top: the convention of "
                             "docs/opensees.md)")
        try:
            floors = [int(n) for n in floors]
        except (TypeError, ValueError):
            raise self._fail(f"FLOOR_NODES = {floors!r}: must be a list of node tags") from None
        if not floors:
            raise self._fail("FLOOR_NODES is empty: at least one floor node is needed")
        if len(set(floors)) != len(floors):
            raise self._fail(f"FLOOR_NODES = {floors}: a node is listed twice")
        for n in floors:
            if n not in existing:
                raise self._fail(f"FLOOR_NODES: node {n} does not exist in the model")
        if n_stories is not None and len(floors) != n_stories:
            raise self._fail(f"FLOOR_NODES has {len(floors)} floors; this structure has N = {n_stories}")
        n = len(floors)
        dof = names.get("LATERAL_DOF", 1)
        ndf = {len(ops.nodeDisp(node)) for node in floors}
        if isinstance(dof, bool) or not isinstance(dof, int) or not all(1 <= dof <= k for k in ndf):
            raise self._fail(f"LATERAL_DOF = {dof!r}: must be a degree of freedom of the floor nodes (1..{min(ndf)})")
        dampers = names.get("DAMPER_NODES")
        default = {j: (floors[j - 2] if j > 1 else None, floors[j - 1]) for j in range(1, n + 1)}
        if dampers is None:
            dampers = default
        elif not isinstance(dampers, Mapping):
            raise self._fail(f"DAMPER_NODES = {dampers!r}: must be a dict story -> (node_below, node_above)")
        else:
            given = dict(default)
            for story, pair in dampers.items():
                if isinstance(story, bool) or not isinstance(story, int) or not 1 <= story <= n:
                    raise self._fail(f"DAMPER_NODES: story {story!r} must be an integer in 1..{n}")
                if not (isinstance(pair, (tuple, list)) and len(pair) == 2):
                    raise self._fail(f"DAMPER_NODES[{story}] = {pair!r}: must be (node_below, node_above)")
                for node in pair:
                    if node is not None and node not in existing:
                        raise self._fail(f"DAMPER_NODES[{story}]: node {node} does not exist in the model")
                if pair[1] is None:
                    raise self._fail(f"DAMPER_NODES[{story}]: node_above must be a node")
                given[story] = (pair[0], pair[1])
            dampers = given
        masses = names.get("FLOOR_MASSES")
        if masses is None:
            masses = [ops.nodeMass(node, dof) for node in floors]
        masses = np.asarray(masses, dtype=float)
        if masses.shape != (n,) or not np.all(np.isfinite(masses)) or np.any(masses <= 0.0):
            raise self._fail(f"floor masses {masses.tolist()} kg (FLOOR_MASSES, or the floor nodes' masses in "
                             f"DOF {dof}): must be {n} finite values > 0")
        #: the script's module-level names (its own conventions beyond this module's, e.g. the
        #: elements whose responses a study reads)
        self.script_names = {k: v for k, v in names.items() if not k.startswith("__")}
        self.floor_nodes = floors
        self.lateral_dof = dof
        self.damper_nodes = dampers
        self.floor_masses_kg = masses
        # Gamma[:, j]: the floor loads of a unit force of damper j (only where the nodes are floors;
        # the feedthrough of a damper between other nodes is not seen by the floors' acceleration)
        gamma = np.zeros((n, n))
        index = {node: i for i, node in enumerate(floors)}
        for story, (below, above) in dampers.items():
            if above in index:
                gamma[index[above], story - 1] -= 1.0
            if below in index:
                gamma[index[below], story - 1] += 1.0
        self._gamma_over_m = gamma / masses[:, None]
        self._gamma_over_m_rows = self._gamma_over_m.tolist()
        self._floor_index = index
        self._mass_nodes = [(node, ops.nodeMass(node, dof)) for node in ops.getNodeTags()
                            if len(ops.nodeDisp(node)) >= dof and ops.nodeMass(node, dof) > 0.0]
        ops.wipeAnalysis()
        setup = names.get("setup_analysis")
        try:
            if setup is None:
                ops.constraints("Transformation")
                ops.numberer("RCM")
                ops.system("BandGeneral")
                ops.test("NormDispIncr", 1e-10, 50)
                ops.algorithm("Newton")
                ops.integrator("Newmark", 0.5, 0.25)
                ops.analysis("Transient")
            else:
                setup(ops)
        except Exception as exc:
            raise self._fail(f"setup_analysis raised {type(exc).__name__}: {exc}{self._new_log()}") from None
        # the jump of the held loads carried by loads (the default Newmark average acceleration,
        # exact for it) or by moving the committed accelerations (a script's own integrator)
        self._carry_jump = setup is None
        self._add_patterns(floors, dampers, dof)
        self._ag = 0.0  # ground acceleration of the last step
        self._f_list = [0.0] * n  # damper forces of the last step
        self._read_state()

    def _add_patterns(self, floors, dampers, dof) -> None:
        """The unit's two load patterns, made once: the ground's ``UniformExcitation`` (a
        ``Constant`` series of factor 1; its ``factor`` parameter is the held value) and a
        ``Plain`` pattern with one nodal load per damper node (each a ``loadAtNode`` parameter)."""
        ops = self.ops
        ops.timeSeries("Constant", _GROUND_TAG, "-factor", 1.0)
        ops.pattern("UniformExcitation", _GROUND_TAG, dof, "-accel", _GROUND_TAG, "-fact", 1.0)
        ops.parameter(_PARAMETER_TAG, "loadPattern", _GROUND_TAG, "factor")
        ops.updateParameter(_PARAMETER_TAG, 0.0)
        ops.timeSeries("Constant", _LOAD_TAG, "-factor", 1.0)
        ops.pattern("Plain", _LOAD_TAG, _LOAD_TAG)
        nodes = []
        for story, (below, above) in sorted(dampers.items()):
            for node in (above, below):
                if node is not None and node not in nodes:
                    nodes.append(node)
        n = len(floors)
        #: per damper node: its load of unit damper forces (row of a nodes x N matrix)
        self._load_map = np.zeros((len(nodes), n))
        for story, (below, above) in dampers.items():
            self._load_map[nodes.index(above), story - 1] -= 1.0
            if below is not None:
                self._load_map[nodes.index(below), story - 1] += 1.0
        # the mass of a damper node's equation in the lateral DOF: its own and that of the nodes
        # tied to it (equalDOF); 0: massless, no jump to carry
        tied = {}
        for retained in ops.getRetainedNodes():
            for constrained in ops.getConstrainedNodes(retained):
                tied.setdefault(int(retained), []).append(int(constrained))
        self._node_mass = np.array([ops.nodeMass(node, dof) + sum(ops.nodeMass(c, dof) for c in tied.get(node, ())
                                                                  if len(ops.nodeDisp(c)) >= dof)
                                    for node in nodes])
        self._load_params = []
        for k, node in enumerate(nodes, start=1):
            load = [0.0] * len(ops.nodeDisp(node))
            ops.load(node, *load)
            ops.parameter(_PARAMETER_TAG + k, "loadPattern", _LOAD_TAG, "loadAtNode", node, dof)
            self._load_params.append(_PARAMETER_TAG + k)
        self._load_nodes = nodes
        #: (damper node index, story index, sign) of each damper load on a node
        self._load_terms = [(k, j, float(s)) for k, row in enumerate(self._load_map) for j, s in enumerate(row)
                            if s != 0.0]
        self._node_mass = self._node_mass.tolist()
        #: per floor: the index of its damper node, or None
        self._floor_load_row = [nodes.index(node) if node in nodes else None for node in floors]
        self._loads = [0.0] * len(nodes)  # the values the load parameters hold
        self._damper_loads = [0.0] * len(nodes)  # the damper loads of the last step
        self._d_ground = 0.0  # carried jump: OpenSees' committed acceleration - the true one, every mass
        self._d_nodes = [0.0] * len(nodes)  # the same at each damper node, over the ground's

    @property
    def n_stories(self) -> int:
        """Floors (N).

        Returns
        -------
        int
        """
        return len(self.floor_nodes)

    def _new_log(self) -> str:
        """OpenSees' messages since the last call, on one line (prefixed by ': OpenSees: ')."""
        try:
            with open(self._log_path, encoding="utf-8", errors="replace") as fh:
                fh.seek(getattr(self, "_log_offset", 0))
                text = fh.read()
                self._log_offset = fh.tell()
        except OSError:
            return ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return f"; OpenSees: {' | '.join(lines)}" if lines else ""

    def _log_size(self) -> int:
        try:
            return os.lseek(self._log_fd, 0, os.SEEK_END)
        except OSError:
            return 0

    def _read_state(self) -> None:
        ops, dof, floors = self.ops, self.lateral_dof, self.floor_nodes
        self._x = [ops.nodeDisp(node, dof) for node in floors]
        self._v = [ops.nodeVel(node, dof) for node in floors]
        a = [ops.nodeAccel(node, dof) for node in floors]
        if self._carry_jump:  # OpenSees' accelerations carry the jump's offset
            dg, dn = self._d_ground, self._d_nodes
            a = [ai - dg - (dn[r] if r is not None else 0.0) for ai, r in zip(a, self._floor_load_row)]
        self._a = a

    # -- stepping -----------------------------------------------------------------------------
    def step(self, ground_accel_m_per_s2: float, damper_forces_N: Sequence[float], dt_s: float) -> None:
        """Advance by ``dt_s`` with the ground acceleration and the damper forces held over the step.

        Parameters
        ----------
        ground_accel_m_per_s2 : float
            Ground acceleration xg'' [m/s2].
        damper_forces_N : sequence of float
            ``f_1..f_N`` [N], the force of the damper in each story (0 where none).
        dt_s : float
            Step [s] (> 0).

        Raises
        ------
        OpenSeesStepError
            When OpenSees does not converge. The outputs keep the last converged step; every
            later step raises the same error (openseespy has no revert to the last commit).
        """
        if self.closed:
            raise RuntimeError(f"{self.script.name}: the OpenSees structure is closed")
        if self.failure:
            raise OpenSeesStepError(f"{self.failure} (no step after a failed one)")
        ops = self.ops
        ag = float(ground_accel_m_per_s2)
        forces = [float(f) for f in damper_forces_N]
        if len(forces) != self.n_stories:
            raise ValueError(f"damper forces: {len(forces)} given, {self.n_stories} needed")
        if not (math.isfinite(ag) and all(map(math.isfinite, forces))):
            raise ValueError("ground acceleration and damper forces must be finite")
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s = {dt_s!r} s: must be finite and > 0")
        # (plain floats: N is small, and numpy's per-call cost would be most of a step's time)
        damper_loads = [0.0] * len(self._load_nodes)
        for k, j, sign in self._load_terms:
            if forces[j]:
                damper_loads[k] += sign * forces[j]
        self._log_offset = self._log_size()  # a failure reports this step's messages only
        if self._carry_jump:
            status = self._advance_carrying_jump(ag, damper_loads, dt_s)
        else:
            self._set_loads(ag, damper_loads)
            self._jump_accelerations(ag - self._ag, np.subtract(forces, self._f_list))
            status = ops.analyze(self.substeps, dt_s / self.substeps)
        if status != 0:
            self.failure = (f"{self.script}: t = {self.time_s!r} s: OpenSees did not converge in the step of {dt_s!r} s "
                            f"(analyze returned {status}){self._new_log() or '; OpenSees gave no message'}")
            raise OpenSeesStepError(self.failure)
        self._ag = ag
        self._f_list = forces
        self._damper_loads = damper_loads
        self.time_s += dt_s
        self._read_state()

    def _set_loads(self, ground_factor: float, loads: list) -> None:
        """The held loads: the ground pattern's factor and the damper nodes' loads (changed ones only)."""
        update = self.ops.updateParameter
        update(_PARAMETER_TAG, ground_factor)
        held = self._loads
        for k, value in enumerate(loads):
            if value != held[k]:
                update(self._load_params[k], value)
                held[k] = value

    def _advance_carrying_jump(self, ag: float, damper_loads: list, dt_s: float) -> int:
        """One communication step with the acceleration jump carried by loads (Newmark average acceleration).

        With gamma = 1/2, beta = 1/4 the step's new displacement and velocity depend on the start
        acceleration a_n only through the inertia term ``-M a_n`` of the equation of motion, so
        starting from OpenSees' committed acceleration ``s`` with the extra load ``M (w - s)`` gives
        exactly the step that starts from ``w``. Its computed end acceleration is then the true one
        plus ``d = w - s``; so the next start needs ``d' = jump - d``, and within a step (no jump)
        ``d' = -d`` at each sub-step. The ground's part is uniform over the masses (the factor of
        the UniformExcitation pattern: ``-M (ag - d_g)``), the dampers' at their nodes' masses.
        """
        ops = self.ops
        dg = -(ag - self._ag) - self._d_ground
        dn = [(load - before) / m - d if m > 0.0 else 0.0
              for load, before, m, d in zip(damper_loads, self._damper_loads, self._node_mass, self._d_nodes)]
        masses = self._node_mass
        h = dt_s / self.substeps
        status = 0
        for _ in range(self.substeps):
            self._set_loads(ag - dg, [load + m * d if d else load for load, m, d in zip(damper_loads, masses, dn)])
            status = ops.analyze(1, h)
            if status != 0:
                break
            dg, dn = -dg, [-d for d in dn]
        # after the last sub-step OpenSees' accelerations are the true ones plus the (dg, dn) it
        # ran with, before the flip: keep those
        self._d_ground, self._d_nodes = -dg, [-d for d in dn]
        return status

    def _jump_accelerations(self, dag: float, df: np.ndarray) -> None:
        """Start the step from the acceleration of the held loads (ZOH: it jumps with them at t_k).

        Newmark starts from the committed acceleration, the equilibrium with the previous step's
        loads; the loads held over this step change it by ``-dag`` (every mass in the lateral DOF)
        plus the damper loads' change over the mass they act on (floors: ``Gamma df / m``). The
        integrator reads the new values after ``domainChange``.
        """
        if dag == 0.0 and not np.any(df):
            return
        ops, dof = self.ops, self.lateral_dof
        da_floor = self._gamma_over_m @ df
        for node, m in self._mass_nodes:
            da = -dag
            i = self._floor_index.get(node)
            if i is not None:
                da += da_floor[i]
            else:
                for story, (below, above) in self.damper_nodes.items():
                    da += (df[story - 1] * ((node == below) - (node == above))) / m
            ops.setNodeAccel(node, dof, ops.nodeAccel(node, dof) + da, "-commit")
        ops.domainChange()

    # -- outputs ------------------------------------------------------------------------------
    def absolute_acceleration_m_per_s2(self, damper_forces_N: Sequence[float]) -> np.ndarray:
        """Floor absolute accelerations at the current state with the damper forces given.

        Parameters
        ----------
        damper_forces_N : sequence of float
            ``f_1..f_N`` [N] currently set.

        Returns
        -------
        ndarray
            [m/s2], floors bottom to top.
        """
        return np.array(self._absolute_acceleration(damper_forces_N))

    def _absolute_acceleration(self, damper_forces_N) -> list:
        ag = self._ag
        df = [float(f) - g for f, g in zip(damper_forces_N, self._f_list)]
        if not any(df):
            return [a + ag for a in self._a]
        return [a + ag + sum(g * d for g, d in zip(row, df)) for a, row in zip(self._a, self._gamma_over_m_rows)]

    def outputs(self, damper_forces_N: Sequence[float]) -> list[float]:
        """Every output, in :func:`output_names` order.

        Parameters
        ----------
        damper_forces_N : sequence of float
            ``f_1..f_N`` [N] currently set (for the accelerations' feedthrough).

        Returns
        -------
        list of float
        """
        x, v = self._x, self._v
        drift = [b - a for a, b in zip([0.0] + x[:-1], x)]
        drift_v = [b - a for a, b in zip([0.0] + v[:-1], v)]
        return x + v + self._absolute_acceleration(damper_forces_N) + drift + drift_v

    @property
    def displacement_m(self) -> np.ndarray:
        """Floor displacements relative to the ground [m].

        Returns
        -------
        ndarray
        """
        return np.array(self._x)

    @property
    def velocity_m_per_s(self) -> np.ndarray:
        """Floor velocities relative to the ground [m/s].

        Returns
        -------
        ndarray
        """
        return np.array(self._v)

    def close(self) -> None:
        """Release the process's OpenSees model (wipe it) so that another frame can be opened."""
        if self.closed:
            return
        self.closed = True
        ops = self.ops
        owner = getattr(ops, _OWNER_ATTR, None)
        if owner is not None and owner() is self:
            ops.wipe()
            setattr(ops, _OWNER_ATTR, None)
        try:
            os.close(self._log_fd)
            os.remove(self._log_path)
        except OSError:
            pass

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: nothing left to release
            pass
