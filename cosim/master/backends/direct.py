"""The "direct" backend of the master: the FMUs' physics in-process, without FMI.

One small adapter per FMU type (:class:`DirectShearFrame` and :class:`DirectOpenSeesStructure`
in :mod:`.direct_structures`, :class:`DirectMRDamper` in :mod:`.direct_damper`,
:class:`DirectMRController` in :mod:`.direct_controller`, each on :class:`DirectUnit` of
:mod:`.direct_unit`; this module: the registry and the backend) exposes the same variables as the FMU (names, causality, type,
start value, declared output dependencies: taken from the FMU's own variable table, the one
place each variable is described) and reproduces the FMU's semantics by calling the physics
classes directly:

* inputs are stored when set; a setter marks the outputs stale;
* outputs with direct feedthrough are evaluated lazily, at the current state with the inputs
  currently set (ShearFrame ``absolute_acceleration[i]`` of ``damper_force[j]``; MRDamper ``force``
  of ``displacement``, ``velocity``, ``voltage``), exactly like the FMU getters;
* state outputs are functions of the state (``displacement[i]``, ``z``, ...);
* the controller's outputs are computed in its step from the inputs of ``t_k`` and held (a
  sampled controller, no feedthrough); before the first step they are the start values;
* a rejected step (non-finite input, physics error, non-finite new state) raises
  :class:`~cosim.builds.fmi_host.FmuCallError` naming the instance, ``fmi2DoStep`` (the FMI call it
  stands for), the time, status Discard and the reason, as the FMU backend does.

It is a second implementation of the FMU wiring (a test runs both backends on the same system
and compares every recorded signal), and the baseline of the master's speed benchmark: the
per-step paths use precomputed index lists and plain floats, no per-step dict building.

Differences from the FMUs, on error paths only: invalid parameters raise at
``exit_initialization`` (the FMU latches the error and rejects every step, so the error surfaces
at the first ``fmi2DoStep``); a rejected step is not rolled back (the master stops the run).

Every adapter implements the interface the master uses for both backends:

``name``, ``model``, ``variables`` (name -> :class:`Var`), ``dependencies`` (output -> inputs
with direct feedthrough), ``enter_initialization(t0, parameters)``, ``exit_initialization()``,
``reader(names) -> f()`` returning the values in order, ``value(name)``,
``writer(names) -> f(values)``, ``stepper() -> f(t, h)``, ``free()``, ``freed``.
"""


from __future__ import annotations

from typing import Optional

from .base import Backend
from .direct_controller import DirectMRController
from .direct_damper import DirectMRDamper
from .direct_structures import DirectOpenSeesStructure, DirectShearFrame, DirectStructure
from .direct_unit import DirectUnit, Var

__all__ = [
    "DirectBackend",
    "Var",
    "DirectUnit",
    "DirectShearFrame",
    "DirectStructure",
    "DirectMRDamper",
    "DirectMRController",
    "DirectOpenSeesStructure",
    "DIRECT_MODELS",
    "make_direct_unit",
]

#: Model name (the FMU's modelName) -> direct adapter class.
DIRECT_MODELS = {
    "ShearFrame": DirectShearFrame,
    "MRDamper": DirectMRDamper,
    "MRController": DirectMRController,
    "OpenSeesStructure": DirectOpenSeesStructure,
}


def make_direct_unit(model: str, name: str, n_stories: int = 3, clock: Optional[list] = None) -> DirectUnit:
    """Direct adapter of ``model`` (a key of :data:`DIRECT_MODELS`) named ``name``.

    Parameters
    ----------
    model : str
        Model name (``"ShearFrame"``, ``"MRDamper"``, ``"MRController"``).
    name : str
        Instance name.
    n_stories : int
        Stories.
    clock : list, optional
        One element: the master's current communication time.

    Returns
    -------
    DirectUnit
    """
    if model not in DIRECT_MODELS:
        raise ValueError(f"model = {model!r}: the direct backend knows {sorted(DIRECT_MODELS)}")
    return DIRECT_MODELS[model](name, n_stories, clock)


class DirectBackend(Backend):
    """The FMUs' physics in-process: one :func:`make_direct_unit` adapter per instance."""

    name = "direct"

    def check_models(self, sim) -> None:
        unknown = sorted({m for m in sim.models.values() if m not in DIRECT_MODELS})
        if unknown:
            raise ValueError(f"models {unknown}: the {self.name} backend knows {sorted(DIRECT_MODELS)}")

    def make_unit(self, sim, name: str, model: str, clock: list, shared_log: list):
        if getattr(DIRECT_MODELS.get(model), "needs_model_file", False):
            return DIRECT_MODELS[model](name, sim.n_stories, clock, model_file=sim.fmu_paths.get(model))
        return make_direct_unit(model, name, sim.n_stories, clock)
