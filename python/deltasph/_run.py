"""Running cases from Python: the command line's ``run`` and ``resume`` (the same checks, files
and bits), with Python's own Ctrl-C and progress."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, Callable, Dict, NamedTuple, Optional

from . import _deltasph
from ._errors import DivergedError, RunError
from ._output import PathLike, Run
from ._progress import make as make_progress


class Key(NamedTuple):
    """A key of a case: its default (None where it has none) and what it allows."""

    default: Any
    allowed: str
    #: the default as TOML text, as ``deltasph cases --keys`` prints it ("unset": none)
    default_toml: str


def cases() -> Dict[str, str]:
    """The built-in cases and what each is (``deltasph cases``)."""
    return dict(_deltasph.cases())


def keys(case: str) -> Dict[str, Key]:
    """Every key of ``case`` with its default and what it allows (``deltasph cases --keys
    CASE``); raises :class:`ConfigError` for an unknown case."""
    out: Dict[str, Key] = {}
    for k, default, allowed in _deltasph.keys(case):
        value = None if default == "unset" else _deltasph.parse_toml(f"v = {default}")["v"]
        out[k] = Key(value, allowed, default)
    return out


def config(case: str = "oscillating_drop", **keys: Any) -> Dict[str, Any]:
    """The resolved configuration of ``case`` with ``keys`` (``deltasph run CASE --set …
    --print-config``) as a dict: every default filled in, checked as a run checks it."""
    return _deltasph.parse_toml(_deltasph.resolve(case, **keys))


def _note(e: BaseException, text: str) -> None:
    if hasattr(e, "add_note"):  # Python 3.11+
        e.add_note(text)


def _finish(path: Path, progress: Any) -> Run:
    r = Run(path)
    if progress is True:
        s = r.summary
        sys.stderr.write(
            f"deltasph: {s['status']}: {s['case']}, {s['steps']} steps in {s['wall_s']:.2f} s, "
            f"E_tot drift {s['e_tot_drift_over_e_m0']:.3e} E_m0 → {path}\n"
        )
    return r


def _drive(call: Callable[[], Any], out: Path, bar: Any, stopped: str) -> Any:
    """``call()`` (a run or a resume into ``out``) with its progress ``bar`` closed at the end: a
    KeyboardInterrupt gets a note naming the checkpoint and what continues it (``stopped``), a
    diverged run's RunError becomes a DivergedError."""
    try:
        return call()
    except KeyboardInterrupt as e:
        _note(e, f"deltasph: the run stopped with a checkpoint in {out}; {stopped}")
        raise
    except RunError as e:
        raise _diverged(e) from None
    finally:
        if hasattr(bar, "close"):
            bar.close()


def _diverged(e: RunError) -> RunError:
    """A run error whose run diverged (its summary says so) as a DivergedError."""
    if e.path is not None:
        try:
            status = json.loads((Path(e.path) / "summary.json").read_text())["status"]
        except (OSError, ValueError, KeyError):
            status = None
        if status == "diverged":
            return DivergedError(e.message, e.path)
    return e


def run(
    case: str = "oscillating_drop",
    out: Optional[PathLike] = None,
    *,
    force: bool = False,
    progress: Any = True,
    **keys: Any,
) -> Run:
    """Run ``case`` (a built-in name or a TOML case file) with ``keys`` (those of
    :func:`keys`, e.g. ``resolution=40, threads=2``) into ``out`` (default
    ``results/CASE``), as ``deltasph run CASE --out OUT --set KEY=VALUE … [--force]`` does:
    the same checks, the same files (energy.csv, probes.csv, summary.json, config.toml,
    checkpoint.bin, figures/, snapshots) with the same bits. Returns the opened run.

    Raises :class:`ConfigError` (naming the key and what it allows) before anything is written,
    :class:`DivergedError` or :class:`SuspectRunError` (their ``run`` is the directory, opened)
    when the command would fail, :class:`RunError` for anything else (a directory holding
    another run: ``force=True`` replaces it).

    Ctrl-C stops the run at the end of its step with a checkpoint and an ``"interrupted"``
    summary, as the command's first SIGINT does, then raises KeyboardInterrupt;
    ``deltasph.open(out).resume()`` continues it. ``progress``: True (a tqdm bar if tqdm is
    installed, else a line on stderr), False, or a callable ``(t, t_end, step)``.
    """
    if out is None:
        name, _ = _deltasph.describe_config(_deltasph.resolve(case, **keys))
        out = os.path.join("results", name)
    out = Path(out)
    bar = make_progress(progress, f"{Path(case).stem}")
    stopped = f"deltasph.open({str(out)!r}).resume() continues it"
    path = _drive(lambda: _deltasph.run(case, out=str(out), force=force, progress=bar, **keys), out, bar, stopped)
    return _finish(Path(path), progress)


def resume(
    path: PathLike,
    *,
    t_end: Optional[float] = None,
    periods: Optional[float] = None,
    threads: Optional[int] = None,
    progress: Any = True,
) -> Run:
    """Continue the run in ``path`` from its checkpoint (``deltasph resume DIR [--set
    t_end=…|periods=…] [--threads N]``): an interrupted or killed run to its end, or a finished
    one to a later ``t_end`` (or ``periods``); the outputs continue bit for bit as if it had
    never stopped. Ctrl-C and ``progress`` as in :func:`run`. Returns the opened run."""
    keys: Dict[str, Any] = {}
    for k, v in (("t_end", t_end), ("periods", periods), ("threads", threads)):
        if v is not None:
            keys[k] = v
    path = Path(path)
    bar = make_progress(progress, path.name)
    _drive(lambda: _deltasph.resume(str(path), progress=bar, **keys), path, bar, "resume it again to continue")
    return _finish(path, progress)
