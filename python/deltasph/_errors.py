"""The exceptions of deltasph (docs/python.md, "Errors")."""

from __future__ import annotations

from typing import Optional


class DeltasphError(Exception):
    """Base class of every error deltasph raises."""


class ConfigError(DeltasphError, ValueError):
    """A case or key refused before anything is written: the command line's message, and

    - ``key``: the key it is about (``"resolution"``, ``"case"``, …), or None;
    - ``allowed``: what the key allows (as ``deltasph cases --keys`` says it; for an unknown key
      the case's known keys), or None;
    - ``line``: the line of the case file, for a case file; ``entry``: the entry (from 1) of an
      array of tables (``[[fluid]]``, ``[[wall]]``).
    """

    def __init__(
        self,
        message: str,
        key: Optional[str] = None,
        allowed: Optional[str] = None,
        line: Optional[int] = None,
        entry: Optional[int] = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.key = key
        self.allowed = allowed
        self.line = line
        self.entry = entry


class RunError(DeltasphError, RuntimeError):
    """A run that failed after it started: ``path`` is its directory (None when it has none)."""

    def __init__(self, message: str, path: Optional[str] = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = path

    @property
    def run(self):
        """The run directory, opened (``deltasph.open(path)``), to read what it wrote."""
        from ._output import open as open_run

        if self.path is None:
            raise ValueError("this error has no run directory")
        return open_run(self.path)


class DivergedError(RunError):
    """The run (or the simulation) diverged: NaN, a density out of range or a particle out of
    the domain. A run's summary.json says ``"status": "diverged"`` and its message names the
    step, time and particle; ``particles_diverged.vtu`` holds the state it stopped at."""


class SuspectRunError(RunError):
    """The run completed, but its energy budget does not close (or a headline figure is not
    finite): ``"status": "suspect"`` in summary.json (the command line exits with 3)."""


class OutputError(DeltasphError, ValueError):
    """A file of a run directory that cannot be read: ``path`` names it, ``line`` the line
    (from 1) of a table where there is one."""

    def __init__(self, message: str, path: Optional[str] = None, line: Optional[int] = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = path
        self.line = line
