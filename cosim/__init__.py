"""Co-simulation master, FMU builder, ground motions and the command line of the project.

``cosim.run(scenario)`` runs one scenario and returns its result (:func:`cosim.runs.run`); it is
imported when first used, so that ``import cosim`` stays light.
"""

__all__ = ["run"]


def __getattr__(name):
    if name == "run":
        from .runs import run

        return run
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
