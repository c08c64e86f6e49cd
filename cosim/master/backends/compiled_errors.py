"""The compiled loop's failures as the direct backend's errors: the C loop reports the unit, the
kind, the index and the values (``err_*`` of ``mrc_run``, mrc_loop.h); the direct adapters of
the run write the text, so that both backends say the same.
"""

from __future__ import annotations

from .compiled_library import (ERR_FLUSH, ERR_INPUT, ERR_OUTPUT, ERR_STATE, ERR_STEP, ERR_TOO_FAST, UNIT_CONTROLLER,
                               UNIT_DAMPER, UNIT_STRUCTURE)

__all__ = ["raise_error"]


def _failed_unit(run):
    """The direct adapter of the unit the C loop names in its error (None: no unit)."""
    r = run.struct
    if r.err_unit == UNIT_STRUCTURE:
        return run.units["structure"]
    if r.err_unit in (UNIT_DAMPER, UNIT_CONTROLLER) and 0 <= r.err_device < len(run.slots):
        slot = run.slots[r.err_device]
        return run.units[slot.damper if r.err_unit == UNIT_DAMPER else slot.controller]
    return None


def raise_error(run) -> None:
    """Raise the direct backend's error for the failure the C loop reported (its adapters' texts).

    Parameters
    ----------
    run : PreparedRun
        The run whose loop failed (its ``struct`` holds the C loop's error fields).
    """
    from fmus.damper import mr_damper_models as dm

    r = run.struct
    unit = _failed_unit(run)
    t, value, kind = r.err_time, r.err_value, r.err_kind
    msg = r.err_msg.decode("utf-8", "replace")
    if kind == ERR_FLUSH and run.flush_error is not None:
        raise run.flush_error
    if unit is None:
        raise RuntimeError(f"compiled closed loop: {msg}")
    if kind == ERR_INPUT:
        raise unit.input_error(t, r.err_index, value)
    if kind == ERR_TOO_FAST:
        try:
            detail = dm.too_fast_message(value, run.sim.step_size_s, int(r.err_value2))
        except (OverflowError, ValueError) as exc:  # what int() of the sub-step count says
            detail = str(exc)
        raise unit.failed_step_error(t, detail)
    if kind == ERR_STATE and unit.model == "ShearFrame":
        raise unit.failed_step_error(t, unit.frame.nonfinite_message(r.err_index, value))
    if kind == ERR_STATE:
        raise unit.state_error(t, value, r.err_value2)
    if kind == ERR_OUTPUT:
        raise unit.output_error(t)
    if kind == ERR_STEP:
        raise unit.failed_step_error(t, msg)
    raise unit._error("fmi2ExitInitializationMode", 0.0, f"parameter check failed: {msg}", 3)
