"""The three FMUs of the project: physics modules (plain numpy/scipy) and thin FMU wiring.

Each sub-package holds the physics of one FMU (``*_models.py`` / ``*_laws.py``, never importing
pythonfmu) and the FMU class (``*_fmu.py``) that only wires variables to it. Physics modules
import each other only relatively, so the builder can bundle the whole package inside each FMU
under a name unique to that FMU (FMUs in one host process share one Python module cache).
"""
