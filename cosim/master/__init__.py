"""The co-simulation master: a connection table, three backends, two orders, one loop.

The master is a small package whose parts can be changed one at a time (libcosim's split):

* :mod:`~cosim.master.system`: the connection table and the propagation order;
* :mod:`~cosim.master.units`: the :class:`Unit` protocol both backends implement, and the FMU
  backend's :class:`FmuUnit` (the one place that touches fmpy's internals);
* :mod:`~cosim.master.algorithms`: the Gauss-Seidel and Jacobi schedules;
* :mod:`~cosim.master.observers`: recording and progress, read only;
* :mod:`~cosim.master.manipulators`: input noise and fixed inputs, the one place a signal is
  changed;
* :mod:`~cosim.master.results`: :class:`CoSimResult` and its JSON record;
* :mod:`~cosim.master.simulation`: :class:`CoSimulation`, which assembles them.

The system is described once, by its **connection table** (docs/master.md), read top to
bottom: each :class:`Connection` copies one output to one input at every communication point::

    Connection(source="structure.velocity[1]", target="damper.velocity")

``ground.acceleration`` is the master's own excitation source: a ground motion sampled on the
communication grid, the value at ``t_k`` held over ``[t_k, t_k+1)``. :func:`default_connections`
is the benchmark system (structure, damper, controller); a system without some instances is the
same table filtered to the instances present (:func:`select_connections`), the inputs left
unconnected keeping their start value or a value from ``fixed_inputs`` (e.g. the damper voltage
of a constant-voltage run: ``fixed_inputs={"damper.voltage": 1.0}``).

:class:`CoSimulation` runs such a system at a fixed communication step ``h`` (default 1 ms) on an
integer step counter, ``t_k = k h`` (never an accumulated sum), with

* backend ``"fmu"``: one :class:`~cosim.builds.fmi_host.FmuInstance` (fmpy) per instance, parameters set
  in initialisation mode; or backend ``"direct"``: the same physics in-process, without FMI
  (:mod:`cosim.master.backends.direct`), the baseline of the speed benchmark; or backend
  ``"compiled"``: the benchmark system's whole loop in C (:mod:`cosim.master.backends.compiled`),
  bit-identical to ``"direct"``; each backend implements one interface
  (:class:`~cosim.master.backends.base.Backend`) and is chosen by name from
  :data:`cosim.master.backends.BACKEND_TYPES`;
* order ``"gauss-seidel"`` (default) or ``"jacobi"``, see :class:`CoSimulation`.

The direct feedthrough of each output (``ModelStructure/Outputs`` of each modelDescription for
the FMU backend) and the connections define a graph on the outputs; a topological sort of it
gives the order in which outputs are read and inputs written within one communication point.
A cycle is an algebraic loop and an error (:class:`AlgebraicLoopError`, naming the variables).

Any failed FMI call stops the run with :class:`~cosim.builds.fmi_host.FmuCallError` naming the instance,
the FMI function and the simulated time; every instance is terminated and freed in all cases.
"""

from fmus.constants import DEFAULT_STEP_S

from .grid import count_steps
from .manipulators import INPUT_NOISE_BAND_HZ
from .observers import PROGRESS_EVERY_STEPS
from .results import CoSimResult, package_versions
from .simulation import BACKENDS, ORDERS, CoSimulation
from .system import (GROUND, GROUND_ACCELERATION, INTERCHANGEABLE_MODELS, SAMPLED_MODELS, AlgebraicLoopError,
                     Connection, DamperSlot, damper_instances, default_connections, propagation_levels,
                     select_connections)
from .units import FmuUnit, Unit

__all__ = [
    "GROUND",
    "GROUND_ACCELERATION",
    "ORDERS",
    "BACKENDS",
    "DEFAULT_STEP_S",
    "INPUT_NOISE_BAND_HZ",
    "PROGRESS_EVERY_STEPS",
    "SAMPLED_MODELS",
    "INTERCHANGEABLE_MODELS",
    "Connection",
    "AlgebraicLoopError",
    "DamperSlot",
    "damper_instances",
    "default_connections",
    "select_connections",
    "propagation_levels",
    "CoSimulation",
    "CoSimResult",
    "FmuUnit",
    "Unit",
    "count_steps",
    "package_versions",
]
