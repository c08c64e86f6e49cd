"""GroundTable FMU: wiring only; the table and its interpolation are ``ground_table``.

Plays a recorded ground acceleration, so that a co-simulation master that knows nothing of our
ground motions (libcosim running the SSP export, DESIGN.md section 4) drives the structure with
the same excitation as our own master. The record is the FMU's ``resources/ground_motion.csv``,
written when the FMU is built (``cosim.builds.ssp``); it is read once, in initialisation mode.

Timing: after ``fmi2DoStep(t0, h)`` the output is ``a(t0 + h)``; in initialisation mode it is
``a(start time)`` (``fmi2SetupExperiment``). Under a Jacobi master such as libcosim's, the value
read after the step from ``t_k`` reaches the structure for its step from ``t_k+1``: the sample
of ``t_k+1``, as our master's own ground source provides it.
"""

from pythonfmu import Fmi2Slave

from fmus import fmu_support as fmi
from fmus.ground import ground_table as gt



def variable_table() -> list:
    """The FMU's variables, in value-reference order (the one place each is described).

    Returns
    -------
    list of VarSpec
    """
    V = fmi.VarSpec
    return [
        V("acceleration", "output", "m/s2",
          "Ground acceleration xg''(t): amplitude_scale times the record (resources/ground_motion.csv) linearly "
          "interpolated at t / time_scale; 0 before t = 0 and after the record; t = end of the last step"),
        V("amplitude_scale", "parameter", "1", "Factor on the record's accelerations (finite; negative flips it)", 1.0),
        V("time_scale", "parameter", "1",
          "Factor on the record's time axis (> 0; 0.2 compresses the record five times)", 1.0,
          min=0.0, min_exclusive=True),
    ]


class GroundTable(Fmi2Slave):
    """Ground-acceleration table player (linear interpolation, zero outside the record)."""

    author = fmi.AUTHOR
    description = ("Ground-acceleration table: a recorded accelerogram (resources/ground_motion.csv), linearly "
                   "interpolated at the communication points, scaled in amplitude and time")
    version = fmi.VERSION
    license = fmi.LICENSE

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.table = variable_table()
        self.w = fmi.Wiring(self, self.table, getters={"acceleration": self._acceleration})
        w = self.w
        self._amp = w.index["amplitude_scale"]
        self._ts = w.index["time_scale"]
        self.record = None  # gt.GroundRecord, read at fmi2EnterInitializationMode
        self.player = None  # gt.GroundTable for the current scales (rebuilt if they change)
        self.time_s = 0.0  # time of the output: start time, then t0 + h of the last step

    # -- output: evaluated when read, from the time and the current parameter values --------
    def _acceleration(self):
        try:
            v = self.w.values
            p = self.player
            if p is None or p.amplitude_scale != v[self._amp] or p.time_scale != v[self._ts]:
                if self.record is None:
                    return 0.0
                p = self.player = gt.GroundTable(self.record, v[self._amp], v[self._ts])
            return p.at(self.time_s)
        except Exception:  # noqa: BLE001 - a getter must never raise into pythonfmu; bad
            return 0.0  # parameters are reported (and latched) at fmi2ExitInitializationMode

    # -- FMI ------------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        if fmi.finite(start_time):
            self.time_s = float(start_time)
        else:
            self.w.latch(f"start time = {start_time!r} s: must be finite; every step will be rejected")

    def enter_initialization_mode(self):
        def load():
            if not self.resources:
                raise ValueError(f"no resources folder: the record {gt.RECORD_FILE_NAME} cannot be found")
            self.record = gt.read_record(f"{self.resources}/{gt.RECORD_FILE_NAME}")

        if not self.w.guarded("reading the ground-motion record", load):
            self.w.latch(f"no usable record in resources/{gt.RECORD_FILE_NAME}: see the previous message; "
                         "every step will be rejected")

    def exit_initialization_mode(self):
        def build():
            v = self.w.values
            if self.record is not None:
                self.player = gt.GroundTable(self.record, v[self._amp], v[self._ts])

        self.w.initialize(build)

    def do_step(self, current_time, step_size):
        w = self.w
        msg = w.step_rejection(step_size)
        if msg:
            return w.discard(msg)
        if not fmi.finite(current_time):
            return w.discard(f"communication point = {current_time!r} s: must be finite (step rejected)")
        self.time_s = current_time + step_size
        return True

    def _get_fmu_state(self):
        return self.w.get_state([self.time_s])

    def _set_fmu_state(self, state):
        def set_time(hidden):
            self.time_s = float(hidden[0])

        self.w.restore(state, set_time)

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        return fmi.finish_model_description(root, self.table, fmi.DEFAULT_STEP_S)
