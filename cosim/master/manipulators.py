"""Manipulators: the one place where the master changes a signal on its way to an input.

Two manipulations exist (libcosim's ``override_manipulator`` is the model):

* **fixed inputs**: ``{"instance.input": value}`` for inputs that no connection drives, set once
  in initialisation mode (:meth:`InputManipulator.apply_fixed`);
* **measurement noise** on connected inputs (:data:`INPUT_NOISE_BAND_HZ`): at every transfer
  into that input at ``t_k`` the master writes ``value + n_k`` (:meth:`InputManipulator.set_op`).

Everything else the master transfers goes through :func:`set_op` unchanged.
"""

from __future__ import annotations

import math
import operator
from typing import Callable, Mapping, Sequence

import numpy as np

__all__ = ["INPUT_NOISE_BAND_HZ", "check_noise_spec", "noise_samples", "gather", "set_op", "noisy_set_op",
           "InputManipulator"]

#: Default band [Hz] of :class:`~cosim.master.CoSimulation`'s ``input_noise`` (2-tuple specs).
INPUT_NOISE_BAND_HZ = (0.0, 100.0)


def check_noise_spec(port: str, spec, h: float) -> tuple:
    """Check one ``input_noise`` entry and complete it with the default band.

    Parameters
    ----------
    port : str
        The noisy input, ``"instance.input"`` (in messages).
    spec : tuple
        ``(rms, seed)`` or ``(rms, seed, f_low_hz, f_high_hz)``.
    h : float
        Communication step [s]: the band's upper edge is capped at ``1/(2 h)``.

    Returns
    -------
    tuple
        ``(rms, seed, f_low_hz, f_high_hz)`` as float, int, float, float.

    Raises
    ------
    ValueError
        Naming ``input_noise[port]``, the value and the rule.
    """
    what = f"input_noise[{port!r}]"
    if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 4):
        raise ValueError(f"{what} = {spec!r}: must be (rms, seed) or (rms, seed, f_low_hz, f_high_hz)")
    rms, seed = spec[0], spec[1]
    f_low, f_high = (spec[2], spec[3]) if len(spec) == 4 else INPUT_NOISE_BAND_HZ
    for name, v in (("rms", rms), ("f_low_hz", f_low), ("f_high_hz", f_high)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"{what}: {name} = {v!r}: must be finite and >= 0")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{what}: seed = {seed!r}: must be an integer >= 0")
    f_high = min(float(f_high), 0.5 / h)  # never above the grid's Nyquist frequency
    if not f_low < f_high:
        raise ValueError(f"{what}: band [{f_low!r}, {f_high!r}] Hz: must have f_low_hz < f_high_hz <= 1/(2 h)")
    return float(rms), int(seed), float(f_low), f_high


def noise_samples(input_noise: Mapping[str, tuple], n_steps: int, h: float) -> dict:
    """The noise of a run on its communication grid.

    Parameters
    ----------
    input_noise : mapping
        ``{port: (rms, seed, f_low_hz, f_high_hz)}`` as :func:`check_noise_spec` returns.
    n_steps : int
        Steps of the run.
    h : float
        Communication step [s].

    Returns
    -------
    dict
        ``{port: list of n_steps + 1 samples}`` at ``t_k = k h``.
    """
    from ..scenarios.ground_motions import band_limited_white_noise

    out = {}
    times = np.arange(n_steps + 1, dtype=float) * h
    for port, (rms, seed, f_low, f_high) in input_noise.items():
        if n_steps < 1:
            out[port] = [0.0] * (n_steps + 1)
            continue
        noise = band_limited_white_noise(n_steps * h, h, f_low, f_high, rms, seed)
        out[port] = np.asarray(noise.at(times), dtype=float).tolist()
    return out


def gather(slots: Sequence[int]) -> Callable[[list], Sequence[float]]:
    """A function picking the values at ``slots`` from the value cache.

    Parameters
    ----------
    slots : sequence of int
        Indices into the cache.

    Returns
    -------
    callable
        ``pick(val) -> sequence`` of ``val[s]`` for ``s`` in ``slots``.
    """
    if len(slots) == 1:
        s = slots[0]
        return lambda val: (val[s],)
    return operator.itemgetter(*slots)


def set_op(writer, slots, val):
    """The plain transfer: write the cached values at ``slots`` with ``writer``.

    Parameters
    ----------
    writer : callable
        A unit's ``writer(names)`` function.
    slots : sequence of int
        Cache indices of the values, in the writer's order.
    val : list
        The value cache.

    Returns
    -------
    callable
        ``op()``, one step's transfer.
    """
    g = gather(slots)

    def op():
        writer(g(val))

    return op


def noisy_set_op(writer, slots, val, noise, clock, h):
    """Like :func:`set_op`, plus measurement noise.

    ``noise[i]`` (samples on the grid, or None) is added to the i-th value; the sample index
    is the current step ``k = t_k / h`` (``clock[0] = k h`` exactly, so rounding recovers k).

    Parameters
    ----------
    writer, slots, val
        As for :func:`set_op`.
    noise : sequence of (list or None)
        Per written input, its noise samples or None.
    clock : list
        One element: the current communication time [s].
    h : float
        Communication step [s].

    Returns
    -------
    callable
        ``op()``, one step's transfer.
    """
    g = gather(slots)
    noisy = [(i, n) for i, n in enumerate(noise) if n is not None]

    def op():
        values = list(g(val))
        k = round(clock[0] / h)
        for i, n in noisy:
            values[i] += n[k]
        writer(values)

    return op


class InputManipulator:
    """The fixed inputs and the input noise of one run.

    Parameters
    ----------
    fixed_inputs : mapping
        ``{"instance.input": value}``.
    input_noise : mapping
        ``{"instance.input": (rms, seed, f_low_hz, f_high_hz)}`` (checked specs).
    h : float
        Communication step [s].
    """

    def __init__(self, fixed_inputs: Mapping[str, float], input_noise: Mapping[str, tuple], h: float):
        self.fixed_inputs = dict(fixed_inputs)
        self.input_noise = dict(input_noise)
        self.h = h
        self.noise: dict = {}

    def prepare(self, n_steps: int) -> None:
        """Sample the noise of a run of ``n_steps`` steps.

        Parameters
        ----------
        n_steps : int
            Steps of the run.
        """
        self.noise = noise_samples(self.input_noise, n_steps, self.h)

    def apply_fixed(self, units: Mapping[str, object]) -> None:
        """Write the fixed inputs (in initialisation mode, after the parameters).

        Parameters
        ----------
        units : mapping
            Instance name -> unit.
        """
        for inst, unit in units.items():
            fixed = {p.split(".", 1)[1]: v for p, v in self.fixed_inputs.items() if p.split(".", 1)[0] == inst}
            if fixed:
                unit.writer(list(fixed))(list(fixed.values()))

    def set_op(self, unit, cs, slot, val, clock):
        """The write of the connections ``cs`` (all into ``unit``): plain, or with noise.

        Parameters
        ----------
        unit : Unit
            The target instance.
        cs : sequence of Connection
            Connections into ``unit``.
        slot : mapping
            Source port -> cache index.
        val : list
            The value cache.
        clock : list
            One element: the current communication time [s].

        Returns
        -------
        callable
            ``op()``, one step's transfer.
        """
        writer = unit.writer([c.target_variable for c in cs])
        slots = [slot[c.source] for c in cs]
        noise = [self.noise.get(c.target) for c in cs]
        if all(n is None for n in noise):
            return set_op(writer, slots, val)
        return noisy_set_op(writer, slots, val, noise, clock, self.h)
