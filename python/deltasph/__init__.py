"""deltasph: a δ-SPH fluid solver with an exact energy budget, from Python.

Run a case and read every output as NumPy arrays (docs/python.md)::

    import deltasph
    run = deltasph.run("dam_break", out="runs/db", resolution=20, threads=2)
    run.energy["E_tot"], run.summary["status"], run.snapshot(-1).positions

- :func:`cases`, :func:`keys`, :func:`config`: the built-in cases, their keys, a resolved
  configuration;
- :func:`run`, :func:`resume`: ``deltasph run`` and ``deltasph resume`` (the same files, bit for
  bit), with progress and Ctrl-C;
- :func:`open` → :class:`Run`: a run directory's tables, summary, configuration and snapshots;
- :class:`Simulation`: a case advanced step by step, its particle state and energy budget.
"""

from ._deltasph import Simulation, __version__
from ._errors import ConfigError, DeltasphError, DivergedError, OutputError, RunError, SuspectRunError
from ._output import Run, Snapshot, open, read_csv, read_vtu
from ._run import Key, cases, config, keys, resume, run

__all__ = [
    "ConfigError",
    "DeltasphError",
    "DivergedError",
    "Key",
    "OutputError",
    "Run",
    "RunError",
    "Simulation",
    "Snapshot",
    "SuspectRunError",
    "__version__",
    "cases",
    "config",
    "keys",
    "open",
    "read_csv",
    "read_vtu",
    "resume",
    "run",
]
