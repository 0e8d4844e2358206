"""tikwrc: trains crossing railway bridges, with the wheel–rail contact element of Bowe &
Mullarkey (2005), Newmark time integration and Taichi kernels.

Importing the package imports neither Taichi nor matplotlib; :mod:`tikwrc.runtime` initialises
Taichi when a run needs it. ``tikwrc.run(...)`` runs a scenario from a script (see
:mod:`tikwrc.api`, which also has ``sweep`` and ``montecarlo``).
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    # tikwrc.run without importing numpy and the models at ``import tikwrc``
    if name == "run":
        from .api import run

        return run
    raise AttributeError(f"module 'tikwrc' has no attribute {name!r}")
