"""Co-simulation master, FMU builder, ground motions and the command line of the project."""
