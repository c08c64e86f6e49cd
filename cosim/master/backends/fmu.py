"""The "fmu" backend of the master: every instance an FMU run through fmpy (:class:`~cosim.master.units.FmuUnit`)."""

from __future__ import annotations

from ..units import FmuUnit
from .base import Backend

__all__ = ["FmuBackend"]


class FmuBackend(Backend):
    """FMUs through fmpy: ``sim.fmu_paths`` gives the ``.fmu`` of each model."""

    name = "fmu"
    runs_fmus = True

    def check_models(self, sim) -> None:
        missing = sorted({m for m in sim.models.values() if m not in sim.fmu_paths})
        if missing:
            raise ValueError(f"fmu_paths: no .fmu given for model(s) {missing} (backend 'fmu')")

    def default_stories(self, sim) -> int:
        if "ShearFrame" not in sim.fmu_paths:
            return 3
        from ...builds.fmi_host import model_description

        md = model_description(sim.fmu_paths["ShearFrame"])
        return sum(1 for v in md.modelVariables
                   if v.causality == "output" and v.name.startswith("displacement["))

    def make_unit(self, sim, name: str, model: str, clock: list, shared_log: list):
        return FmuUnit(sim.fmu_paths[model], name, clock, logging_on=sim.logging_on, shared_log=shared_log)

    def instance_info(self, sim, name: str, model: str, unit) -> dict:
        return {"fmu": str(sim.fmu_paths[model]), "guid": getattr(unit, "guid", None)}
