"""The progress of a run from Python: a tqdm bar when tqdm is installed (``tqdm.auto``: a widget
in a notebook, a bar in a terminal), else a line on stderr (rewritten in place on a terminal
and in a notebook, a new line every 10 s elsewhere); nothing with ``progress=False``."""

from __future__ import annotations

import sys
import time
from typing import Any, Optional


class Progress:
    """A callable ``(t, t_end, step)`` that shows where the run is; ``close()`` ends it."""

    def __init__(self, desc: str) -> None:
        self.desc = desc
        self.bar: Any = None
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            self.bar = tqdm(total=100.0, desc=desc, unit="%", bar_format="{l_bar}{bar}| {n:.1f}% [{elapsed}<{remaining}{postfix}]")
        self.in_place = sys.stderr.isatty() or "ipykernel" in sys.modules
        self.last = 0.0
        self.shown = False

    def __call__(self, t: float, t_end: float, step: int) -> None:
        if t_end <= 0:
            return  # (the run has not started its time loop yet)
        pct = max(0.0, min(100.0, 100.0 * t / t_end))
        if self.bar is not None:
            self.bar.n = pct
            self.bar.set_postfix_str(f"t = {t:.4g} / {t_end:.4g}, step {step}", refresh=False)
            self.bar.refresh()
            return
        now = time.monotonic()
        if self.in_place:
            if now - self.last < 0.25 and pct < 100.0:
                return
            self.last = now
            sys.stderr.write(f"\r{self.desc}: t = {t:.4f} / {t_end:.4f} ({pct:5.1f}%), step {step}   ")
            sys.stderr.flush()
            self.shown = True
        elif now - self.last >= 10.0:
            self.last = now
            sys.stderr.write(f"{self.desc}: t = {t:.4f} / {t_end:.4f} ({pct:.1f}%), step {step}\n")
            sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def make(progress: Any, desc: str) -> Optional[Any]:
    """The progress callable for ``progress``: True (the default display), False or None (none),
    or a callable ``(t, t_end, step)`` of the caller's own (called every 0.1 s)."""
    if progress is True:
        return Progress(desc)
    if not progress:
        return None
    if callable(progress):
        return progress
    raise TypeError(f"progress={progress!r}: True, False or a callable (t, t_end, step)")
