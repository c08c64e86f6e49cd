"""Builds and exports: the FMUs (build), the SSP export and the libcosim runner, the FMU host of the
checks, the generated documentation sections."""
