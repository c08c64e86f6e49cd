"""What the master asks of a backend: :class:`Backend`, the interface every backend implements.

:class:`~cosim.master.CoSimulation` checks its inputs, then hands everything that depends on
how the system is run to its backend: which models it knows, the default number of stories,
the units (one per instance) that the coupling algorithm steps, or the whole run, and what the
result says about the instances.
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence

__all__ = ["Backend"]


class Backend:
    """A way to run a :class:`~cosim.master.CoSimulation`: the default runs the units it makes
    with the coupling algorithm (:meth:`CoSimulation.step_units`).

    Attributes
    ----------
    name : str
        The name it is chosen by (a key of :data:`cosim.master.backends.BACKEND_TYPES`).
    runs_fmus : bool
        It runs ``.fmu`` files (a caller builds or finds them first).
    batches : bool
        It runs many prepared systems in one call (:meth:`prepare`, :meth:`run_batch`,
        :meth:`result_of`).
    runs_any_structure : bool
        It runs any structure model (an OpenSees one too), not only the linear ShearFrame.
    """

    name = ""
    runs_fmus = False
    batches = False
    runs_any_structure = True

    def check_models(self, sim) -> None:
        """Raise ValueError unless the backend can run every model of ``sim``.

        Parameters
        ----------
        sim : CoSimulation
            The system (its ``models`` and ``fmu_paths`` are set).
        """

    def default_stories(self, sim) -> int:
        """The number of stories when ``n_stories`` is not given.

        Parameters
        ----------
        sim : CoSimulation
            The system.

        Returns
        -------
        int
        """
        return 3

    def resolved(self, sim) -> "Backend":
        """The backend that runs ``sim`` (this one; or another it falls back to, with a warning).

        Parameters
        ----------
        sim : CoSimulation
            The system, fully checked.

        Returns
        -------
        Backend
        """
        return self

    def make_unit(self, sim, name: str, model: str, clock: list, shared_log: list):
        """The unit of one instance.

        Parameters
        ----------
        sim : CoSimulation
            The system.
        name, model : str
            Instance and model name.
        clock : list
            ``[t]``, the master's current time (quoted in errors).
        shared_log : list
            Where the units of one run collect their log messages.

        Returns
        -------
        Unit
        """
        raise NotImplementedError(f"backend {self.name!r} makes no units")

    def run(self, sim, duration_s: float, record: Optional[Sequence[str]], decimation: int,
            progress: Optional[Callable[[int, int], None]], sink, chunk_rows: int):
        """Run ``sim`` (the arguments as :meth:`CoSimulation.run`, checked).

        Parameters
        ----------
        sim : CoSimulation
            The system.
        duration_s : float
            End time [s].
        record : sequence of str or None
            Columns to record.
        decimation : int
            Record every n-th step.
        progress : callable or None
            ``progress(k, n_steps)``.
        sink : object or None
            Receives the rows in chunks.
        chunk_rows : int
            Rows per chunk handed to ``sink``.

        Returns
        -------
        CoSimResult
        """
        return sim.step_units(duration_s, record, decimation, progress, sink, chunk_rows)

    def instance_info(self, sim, name: str, model: str, unit) -> dict:
        """What a result's ``info["instances"][name]`` says beyond the model.

        Parameters
        ----------
        sim : CoSimulation
            The system.
        name, model : str
            Instance and model name.
        unit : Unit or None
            The instance's unit in the run (None: none was made).

        Returns
        -------
        dict
        """
        return {}

    def run_info(self, sim) -> dict:
        """Entries the backend adds to a result's ``info``.

        Parameters
        ----------
        sim : CoSimulation
            The system.

        Returns
        -------
        dict
        """
        return {}
