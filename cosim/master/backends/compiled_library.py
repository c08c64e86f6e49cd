"""The compiled backend's C library: its binary interface (the ctypes mirrors of mrc_loop.h and
its constants), and building, caching and loading it.

The library is compiled on first use with the machine's C compiler (``$CC``, else cc or gcc;
the flags of ``MRControllerNative.fmu``, :func:`cosim.native.compile_shared_library`) into a
cache folder (``$MR_COSIM_CACHE``, else ``$XDG_CACHE_HOME/mr-cosim``, else
``~/.cache/mr-cosim``), one library per number of stories, named by a hash of its sources: a
change of the sources compiles anew. Without a C compiler :func:`available` is False.
The loop that uses it: :mod:`cosim.master.backends.compiled`.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import sys
import tempfile
import threading
from pathlib import Path

__all__ = ["cache_dir", "library_path", "library", "unavailable_reason", "available"]

CSRC = Path(__file__).resolve().parents[2] / "csrc"
LOOP_SOURCES = ("mrc_loop.c",)
LOOP_HEADERS = ("mrc_loop.h",)
LAW_SOURCES = ("mrc_law.c", "mrc_lqg.c")

LUGRE, BOUC_WEN = 1, 2
UNIT_STRUCTURE, UNIT_DAMPER, UNIT_CONTROLLER = 1, 2, 3
SRC_CONST, SRC_GROUND, SRC_OUTPUT, SRC_FORCE, SRC_VOLTAGE = 0, 1, 2, 3, 4
ERR_INPUT, ERR_STEP, ERR_STATE, ERR_OUTPUT, ERR_INIT, ERR_TOO_FAST = 1, 2, 3, 4, 5, 6
ERR_FLUSH = 7
DAMPER_OUTPUTS = ("force", "z", "y", "filtered_voltage", "voltage_clip_count")


class Source(ctypes.Structure):
    """ctypes mirror of ``mrc_source`` (mrc_loop.h): where an input's value comes from."""

    _fields_ = [("kind", ctypes.c_int), ("index", ctypes.c_int), ("value", ctypes.c_double)]


class Device(ctypes.Structure):
    """ctypes mirror of ``mrc_device`` (mrc_loop.h): one damper and its controller."""

    _fields_ = [
        ("force_column", ctypes.c_int), ("damper_model", ctypes.c_int), ("damper_p", ctypes.c_double * 14),
        ("damper_vmax", ctypes.c_double), ("bw_zbound", ctypes.c_double), ("bw_linear_hold", ctypes.c_int),
        ("displacement", Source), ("velocity", Source), ("voltage", Source),
        ("ctl_real", ctypes.c_void_p), ("ctl_int", ctypes.c_void_p), ("ctl_G", ctypes.c_void_p),
        ("ctl_G_size", ctypes.c_long), ("ctl_start", ctypes.c_void_p), ("ctl_in", ctypes.c_void_p),
    ]


class Run(ctypes.Structure):
    """ctypes mirror of ``mrc_run`` (mrc_loop.h); its size is checked against the library's."""

    _fields_ = [
        ("n", ctypes.c_int), ("n_dev", ctypes.c_int), ("with_controller", ctypes.c_int),
        ("jacobi", ctypes.c_int), ("n_steps", ctypes.c_long), ("h", ctypes.c_double),
        ("abd", ctypes.c_void_p), ("amat", ctypes.c_void_p), ("ground", ctypes.c_void_p),
        ("fixed_force", ctypes.c_void_p), ("dev", ctypes.c_void_p), ("n_ctl_inputs", ctypes.c_int),
        ("gemv", ctypes.c_void_p),
        ("decimation", ctypes.c_long), ("n_rec", ctypes.c_int), ("rec", ctypes.c_void_p),
        ("out", ctypes.c_void_p),
        ("rows", ctypes.c_long), ("err_unit", ctypes.c_int), ("err_device", ctypes.c_int),
        ("err_kind", ctypes.c_int),
        ("err_index", ctypes.c_int), ("err_time", ctypes.c_double), ("err_value", ctypes.c_double),
        ("err_value2", ctypes.c_double), ("err_msg", ctypes.c_char * 600),
        ("chunk_rows", ctypes.c_long), ("flush", ctypes.c_void_p), ("buffered", ctypes.c_long),
    ]


#: ``int flush(long rows)`` of mrc_run (mrc_loop.h): the recording in chunks.
FLUSH = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_long)


# ---------------------------------------------------------------------------------------------
# Building and loading the library
# ---------------------------------------------------------------------------------------------
def cache_dir() -> Path:
    """Where the compiled libraries are kept (see the module docstring).

    Returns
    -------
    Path
    """
    if os.environ.get("MR_COSIM_CACHE"):
        return Path(os.environ["MR_COSIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mr-cosim"


@functools.lru_cache(maxsize=None)  # the sources do not change while a process runs
def _digest(n_stories: int) -> str:
    from ... import native

    d = hashlib.sha256()
    d.update(native.source_digest(n_stories).encode())
    for name in LOOP_SOURCES + LOOP_HEADERS:
        d.update(name.encode())
        d.update((CSRC / name).read_bytes())
    d.update(" ".join(native.CFLAGS).encode())
    d.update(sys.platform.encode())
    return d.hexdigest()[:20]


def _suffix() -> str:
    return ".dll" if os.name == "nt" else (".dylib" if sys.platform == "darwin" else ".so")


def _compile(n_stories: int, dest: Path) -> None:
    from ... import native

    cc = native.c_compiler()
    if cc is None:
        raise RuntimeError(unavailable_reason())
    with tempfile.TemporaryDirectory(prefix="mrcosim_loop_") as tmp:
        src = Path(tmp)
        native.write_sources(src, n_stories)  # the law, its headers, the generated mrc_model.h
        for name in LOOP_SOURCES + LOOP_HEADERS:
            shutil.copy2(CSRC / name, src / name)
        built = src / ("mrc_loop" + _suffix())
        native.compile_shared_library(src, built, cc, sources=LOOP_SOURCES + LAW_SOURCES, hidden=False,
                                      what="the closed loop")
        dest.parent.mkdir(parents=True, exist_ok=True)
        part = dest.with_name(f"{dest.name}.{os.getpid()}.{threading.get_ident()}.part")
        shutil.copy2(built, part)
        os.replace(part, dest)  # atomic: a concurrent process sees the old file or the new one


def library_path(n_stories: int) -> Path:
    """The cached library for ``n_stories`` (it may not exist yet).

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    Path
    """
    return cache_dir() / f"mrc_loop_n{n_stories}_{_digest(n_stories)}{_suffix()}"


_LIBS: dict = {}
_LOCK = threading.Lock()


def library(n_stories: int) -> ctypes.CDLL:
    """The loaded closed-loop library for ``n_stories`` stories, compiled first if needed.

    Raises RuntimeError if it cannot be compiled (no C compiler, a compiler error).

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    ctypes.CDLL
    """
    from ...builds.build import check_stories

    check_stories(n_stories)
    with _LOCK:
        lib = _LIBS.get(n_stories)
        if lib is not None:
            return lib
        path = library_path(n_stories)
        if not path.is_file():
            try:
                _compile(n_stories, path)
            except OSError:  # an unwritable cache: a private folder for this process
                path = Path(tempfile.mkdtemp(prefix="mrcosim_cache_")) / path.name
                _compile(n_stories, path)
        lib = ctypes.CDLL(str(path))
        lib.mrc_run_one.argtypes = [ctypes.POINTER(Run)]
        lib.mrc_run_one.restype = ctypes.c_int
        lib.mrc_run_batch.argtypes = [ctypes.POINTER(Run), ctypes.c_long]
        lib.mrc_run_batch.restype = ctypes.c_long
        lib.mrc_run_size.restype = ctypes.c_size_t
        lib.mrc_matvec.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_void_p,
                                   ctypes.c_void_p, ctypes.c_void_p]
        lib.mrc_matvec.restype = None
        lib.mrc_damper_series.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                          ctypes.c_int, ctypes.c_long] + [ctypes.c_void_p] * 6 + [
                                          ctypes.c_int, ctypes.POINTER(ctypes.c_int)]
        lib.mrc_damper_series.restype = ctypes.c_long
        if lib.mrc_run_size() != ctypes.sizeof(Run):  # pragma: no cover - a bug, not a user error
            raise RuntimeError(f"mrc_run is {lib.mrc_run_size()} bytes in C, {ctypes.sizeof(Run)} in "
                               "cosim/master/backends/compiled.py: the two declarations differ")
        _LIBS[n_stories] = lib
        return lib


def unavailable_reason() -> str:
    """Why the compiled backend cannot run here (empty when it can).

    Returns
    -------
    str
    """
    from ... import native

    if native.c_compiler() is None:
        return "no C compiler found (set CC or install gcc): the compiled backend is built from C"
    return ""


def available(n_stories: int = 3) -> bool:
    """True if the closed loop for ``n_stories`` is compiled or can be (a C compiler is there).

    Parameters
    ----------
    n_stories : int
        Stories.

    Returns
    -------
    bool
    """
    if n_stories in _LIBS:
        return True
    try:
        return library_path(n_stories).is_file() or not unavailable_reason()
    except (OSError, ValueError):
        return False
