"""Facts shared by every FMU and by the master, each defined here once.

No FMI and no pythonfmu here: the physics modules, the FMU wiring (``fmu_support``) and the
master (``cosim.master``) import these names.
"""

#: Default communication step [s]: each FMU's ``DefaultExperiment`` step, the master's and the
#: scenarios' default, and the step the controller's defaults are designed for (DESIGN.md
#: section 4).
DEFAULT_STEP_S = 1e-3
