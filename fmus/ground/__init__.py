"""GroundTable FMU: a recorded ground acceleration played into a co-simulation (``ground_table``
holds the record file format and the interpolation, ``ground_table_fmu`` the FMU wiring)."""
