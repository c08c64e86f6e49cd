"""A thin host-side handle on one FMI 2.0 co-simulation FMU instance, on top of fmpy.

It resolves variable names to value references once, collects the FMU's log messages (instead
of printing them), and re-raises every failed FMI call as :class:`FmuCallError` naming the
instance, the FMI function, the simulated time and the last messages the FMU logged.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class FmuCallError(RuntimeError):
    """An FMI call returned Discard, Error or Fatal.

    Parameters
    ----------
    instance : str
        Instance name.
    function : str
        The FMI function, e.g. ``"fmi2DoStep"``.
    time : float or None
        Simulated time of the call [s].
    status : int or None
        FMI status returned (None: the call raised otherwise).
    messages : sequence of str
        The FMU's last log messages.
    detail : str
        What else is known (e.g. the exception text when there is no status).
    """

    def __init__(self, instance: str, function: str, time: Optional[float], status: Optional[int],
                 messages: Sequence[str], detail: str = ""):
        self.instance, self.function, self.time, self.status = instance, function, time, status
        self.messages = list(messages)
        when = f" at t = {time:.6g} s" if time is not None else ""
        status_txt = f" returned {STATUS_NAMES[status]}" if status is not None and 0 <= status < 6 else " failed"
        log = ("; FMU log: " + " | ".join(self.messages[-3:])) if self.messages else ""
        super().__init__(f"{instance}: {function}{when}{status_txt}{(': ' + detail) if detail else ''}{log}")


@dataclass(frozen=True)
class LogMessage:
    """One message an FMU logged.

    Parameters
    ----------
    status : int
        FMI status of the message.
    category : str
        Log category.
    message : str
        The text.
    """
    status: int
    category: str
    message: str

    def __str__(self):
        return f"[{STATUS_NAMES[self.status] if 0 <= self.status < 6 else self.status}] {self.message}"


def release_pythonfmu_state(dll) -> None:
    """Work around a use-after-free at process exit in pythonfmu 0.7.0's export library.

    The library keeps its Python bookkeeping in a static ``std::shared_ptr`` that is destroyed
    by an exit handler, then assigned again by the library's ``__attribute__((destructor))``
    (which at process exit runs after the exit handlers, the library never being unloaded:
    it has STB_GNU_UNIQUE symbols, so ``dlclose`` keeps it): freed memory is written and the
    host aborts at exit with "corrupted double-linked list" or similar, at random. Calling the
    library's own ``finalizePythonInterpreter()`` once its instances are freed empties that
    pointer while everything is alive, so both later calls see an empty pointer. Harmless if
    other instances of the same library are still alive (each holds its own reference) and for
    FMUs that do not export the function.

    Parameters
    ----------
    dll : ctypes.CDLL
        The FMU's loaded binary (fmpy's ``FMU2Slave.dll``).
    """
    try:
        fn = dll.finalizePythonInterpreter
    except AttributeError:
        return
    fn.restype = None
    fn.argtypes = []
    fn()


_MODEL_DESCRIPTIONS: dict = {}


def model_description(path):
    """fmpy's ``read_model_description`` of an FMU (a ``.fmu`` file or an extracted folder),
    read once per file version: cached by the resolved path, modification time and size of the
    file (of its ``modelDescription.xml`` for a folder), at most 32 entries. The instances of one
    FMU share the object (nothing here changes it).

    Parameters
    ----------
    path : str or Path
        The FMU.

    Returns
    -------
    fmpy.model_description.ModelDescription
    """
    from fmpy import read_model_description

    path = Path(path)
    source = path / "modelDescription.xml" if path.is_dir() else path
    try:
        st = source.stat()
    except OSError:  # fmpy says what is wrong with it
        return read_model_description(str(path))
    key = (str(source.resolve()), st.st_mtime_ns, st.st_size)
    md = _MODEL_DESCRIPTIONS.get(key)
    if md is None:
        md = read_model_description(str(path))
        if len(_MODEL_DESCRIPTIONS) >= 32:
            del _MODEL_DESCRIPTIONS[next(iter(_MODEL_DESCRIPTIONS))]
        _MODEL_DESCRIPTIONS[key] = md
    return md


class FmuInstance:
    """One instance of a co-simulation FMU, loaded with fmpy.

    Args:
        fmu_path: the ``.fmu`` file (or an already extracted folder).
        instance_name: name of the instance (used in every error message).
        logging_on: switch the FMU's logging on (pythonfmu forwards no message at all without it;
            messages are collected in :attr:`messages`, not printed).
        unzip_dir: an extracted copy to reuse (several instances of one FMU); by default the FMU
            is extracted into a temporary folder removed by :meth:`free`.

    Parameters
    ----------
    fmu_path : str or Path
        The ``.fmu`` file.
    instance_name : str
        Instance name (in every error).
    logging_on : bool
        FMU logging; messages are collected in :attr:`messages`.
    unzip_dir : str or Path, optional
        An already extracted copy of the FMU (shared by many instances).
    """

    def __init__(self, fmu_path, instance_name: str, logging_on: bool = True, unzip_dir=None):
        # fmpy here, not at import: the master imports this module for FmuCallError, and a run
        # of the compiled or direct backend loads no FMU.
        from fmpy import calloc, extract, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.path = Path(fmu_path)
        self.name = instance_name
        self.model_description = model_description(self.path)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self._own_unzip = unzip_dir is None and not self.path.is_dir()
        if self.path.is_dir():
            self.unzip_dir = str(self.path)
        elif unzip_dir is not None:
            self.unzip_dir = str(unzip_dir)
        else:
            self.unzip_dir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix=f"mrcosim_{instance_name}_"))
        self.messages: list[LogMessage] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        # No fmpy.logging.addLoggerProxy here: its native proxy keeps ONE logger for the whole
        # process (the one added last), so every instance's messages went to the instance
        # created last, and a message after that instance was freed called a dead callback (a
        # crash). Our FMUs pass each message as a printf format without arguments (a literal
        # '%' written '%%'), which _on_log undoes; no formatting proxy is needed.
        self.fmu = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.model_description.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self._instantiated = False
        self._freed = False
        self.time: Optional[float] = None
        self.call("instantiate", lambda: self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on))
        self._instantiated = True

    # -- logging -------------------------------------------------------------------------------
    def _on_log(self, component, instance_name, status, category, message):
        text = (message or b"").decode("utf-8", "replace").replace("%%", "%")
        self.messages.append(LogMessage(int(status), (category or b"").decode("utf-8", "replace"), text))

    def messages_text(self) -> list[str]:
        """The log messages received so far, as text.

        Returns
        -------
        list of str
        """
        return [str(m) for m in self.messages]

    # -- calls ---------------------------------------------------------------------------------
    def call(self, function: str, fn):
        """Run an fmpy call; turn any failure into FmuCallError naming instance, call and time.

        Parameters
        ----------
        function : str
            FMI function name (in the error).
        fn : callable
            The fmpy call, without arguments.

        Returns
        -------
        object
            What ``fn`` returns.
        """
        try:
            return fn()
        except FmuCallError:
            raise
        except Exception as exc:  # fmpy raises FMICallException (status attribute) or Exception
            status = getattr(exc, "status", None)
            raise FmuCallError(self.name, function, self.time, status, self.messages_text(),
                               "" if status is not None else str(exc)) from exc

    def vrs(self, names: Sequence[str]) -> list[int]:
        """The value references of variables.

        Parameters
        ----------
        names : sequence of str
            Variable names.

        Returns
        -------
        list of int

        Raises
        ------
        KeyError
            Naming the instance, the missing variables and the file.
        """
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise KeyError(f"{self.name}: no variable(s) {missing} in {self.path.name}")
        return [self.variables[n].valueReference for n in names]

    def setup(self, start_time: float = 0.0, parameters: Optional[dict] = None) -> None:
        """setupExperiment, set parameters, enter and exit initialisation mode.

        Parameters
        ----------
        start_time : float
            Start time [s].
        parameters : dict, optional
            Parameter name -> value, set in initialisation mode.
        """
        self.time = start_time
        self.call("fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start_time))
        self.call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
        if parameters:
            self.set(parameters)
        self.call("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)

    def set(self, values: dict) -> None:
        """Set variables (Real and Integer) by name.

        Parameters
        ----------
        values : dict
            Variable name -> value.
        """
        reals = {k: v for k, v in values.items() if self.variables[k].type == "Real"} if values else {}
        ints = {k: v for k, v in values.items() if self.variables[k].type == "Integer"} if values else {}
        if reals:
            vr = self.vrs(list(reals))
            self.call("fmi2SetReal", lambda: self.fmu.setReal(vr, [float(v) for v in reals.values()]))
        if ints:
            vr = self.vrs(list(ints))
            self.call("fmi2SetInteger", lambda: self.fmu.setInteger(vr, [int(v) for v in ints.values()]))

    def get(self, names: Sequence[str]) -> list:
        """The current values of variables (Real and Integer).

        Parameters
        ----------
        names : sequence of str
            Variable names.

        Returns
        -------
        list
            The values, in the order of ``names``.
        """
        reals = [n for n in names if self.variables[n].type == "Real"]
        out = {}
        if reals:
            vr = self.vrs(reals)
            out.update(zip(reals, self.call("fmi2GetReal", lambda: self.fmu.getReal(vr))))
        ints = [n for n in names if self.variables[n].type == "Integer"]
        if ints:
            vr = self.vrs(ints)
            out.update(zip(ints, self.call("fmi2GetInteger", lambda: self.fmu.getInteger(vr))))
        return [out[n] for n in names]

    def do_step(self, t: float, h: float) -> None:
        """One ``fmi2DoStep`` from ``t`` over ``h``.

        Parameters
        ----------
        t : float
            Communication point [s].
        h : float
            Step size [s].
        """
        self.time = t
        self.call("fmi2DoStep", lambda: self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h))

    def output_names(self) -> list[str]:
        """The names of the FMU's outputs, in model-description order.

        Returns
        -------
        list of str
        """
        return [v.name for v in self.model_description.modelVariables if v.causality == "output"]

    @property
    def freed(self) -> bool:
        """True once :meth:`free` has run."""
        return self._freed

    def free(self) -> None:
        """Terminate (if it was instantiated) and free the instance; safe to call twice."""
        if self._freed:
            return
        self._freed = True
        try:
            if self._instantiated:
                try:
                    self.fmu.terminate()
                except Exception:
                    pass
                self.fmu.fmi2FreeInstance(self.fmu.component)
                release_pythonfmu_state(self.fmu.dll)
                self.fmu.freeLibrary()
        finally:
            if self._own_unzip:
                shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()
        return False
