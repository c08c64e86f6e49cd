"""numpy's BLAS for the compiled loop's matrix-vector products, so that they round as
``numpy.dot`` does: the ``cblas_dgemv`` numpy calls, found beside numpy at load time and checked bit
for bit against ``numpy.dot`` on random matrices of the loop's shapes (plain C loops where that
fails).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from .compiled_library import library

__all__ = ["blas_source", "gemv_address"]

# ---------------------------------------------------------------------------------------------
# numpy's BLAS, so that the products round as numpy.dot does
# ---------------------------------------------------------------------------------------------
_CBLAS_NAMES = ("scipy_cblas_dgemv64_", "cblas_dgemv64_")


def _numpy_blas_candidates() -> list:
    root = Path(np.__file__).resolve().parent
    folders = [root.parent / "numpy.libs", root / ".libs", root / ".dylibs"]
    return [p for f in folders if f.is_dir() for p in sorted(f.iterdir()) if "blas" in p.name.lower()]


@functools.lru_cache(maxsize=None)
def gemv_address(n_stories: int) -> tuple:
    """numpy's ``cblas_dgemv`` (64-bit integers) for the loop, if it reproduces ``numpy.dot``.

    Parameters
    ----------
    n_stories : int
        Stories of the library whose product is checked (the loop's matrix shapes).

    Returns
    -------
    tuple
        ``(address or None, description)``: None means plain C loops (:func:`blas_source`).
    """
    for path in _numpy_blas_candidates():
        try:
            dll = ctypes.CDLL(str(path))
        except OSError:
            continue
        for name in _CBLAS_NAMES:
            fn = getattr(dll, name, None)
            if fn is None:
                continue
            address = ctypes.cast(fn, ctypes.c_void_p).value
            if _same_as_numpy(address, n_stories):
                return address, f"numpy's BLAS ({name} in {path.name}), checked bit for bit against numpy.dot"
            return None, (f"plain C loops: numpy's {name} did not reproduce numpy.dot bit for bit, so the "
                          "products may differ from the direct backend's in the last bit")
    return None, ("plain C loops: no CBLAS with 64-bit integers found beside numpy, so the products may differ "
                  "from the direct backend's in the last bit")


def _same_as_numpy(address: int, n_stories: int) -> bool:
    lib = library(n_stories)
    rng = np.random.default_rng(20261218)
    n = n_stories
    for m, k in ((2 * n, 2 * n + 2), (2 * n, 3 * n + 1), (n, 2 * n + 2), (n, 3 * n + 1), (1 + 2 * n, 3 * n + 2)):
        for _ in range(20):
            a = np.ascontiguousarray(rng.standard_normal((m, k)) * 10.0 ** rng.integers(-6, 6, (m, k)))
            x = rng.standard_normal(k) * 10.0 ** rng.integers(-6, 6, k)
            y = np.empty(m)
            lib.mrc_matvec(address, m, k, a.ctypes.data, x.ctypes.data, y.ctypes.data)
            if not np.array_equal(y, np.dot(a, x)):
                return False
    return True


def blas_source(n_stories: int = 3) -> str:
    """How the closed loop computes its matrix-vector products (see the module docstring).

    Parameters
    ----------
    n_stories : int
        Stories of the library asked.

    Returns
    -------
    str
    """
    return gemv_address(n_stories)[1]
