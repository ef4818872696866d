"""One progress bar for the whole library: a small wrapper over ``tqdm``.

Every long operation (``simulate``/``stream`` counting frames, ``sweep`` counting grid points)
reports progress the same way::

    from taichi_grains.progress import progress_bar

    with progress_bar(total_frames, enabled=progress, unit="frame", desc="simulate") as bar:
        for ...:
            bar.update_to(frames_done)      # an absolute count, not an increment

``enabled`` is what the user passed as ``progress=``:

* ``None``: show the bar when stderr is a terminal (so logs and CI stay clean);
* ``True`` / ``False``: always / never show it (headless runs work: tqdm writes plain lines to
  stderr);
* a callable: no bar; ``enabled(done, total, elapsed_s, eta_s)`` is called on every
  ``update_to`` instead (ETA is NaN until the first new unit is done).

The bar object also exposes ``n``, ``total``, ``elapsed`` [s] and ``eta`` [s] for callers that want
to log them. This module imports no Taichi.
"""

from __future__ import annotations

import math
import sys
import time as _time
from collections.abc import Callable

from tqdm import tqdm

__all__ = ["ProgressBar", "progress_bar"]


class ProgressBar:
    """Counts units done out of ``total``; see ``progress_bar`` (use that to make one)."""

    def __init__(self, total: int, enabled: bool | None | Callable = None, *, unit: str = "it",
                 desc: str | None = None, initial: int = 0, file=None):
        self.total = int(total)
        self.n = self.initial = int(initial)
        self.callback = enabled if callable(enabled) else None
        if self.callback is not None:
            show = False
        elif enabled is None:
            stream = sys.stderr if file is None else file
            show = bool(getattr(stream, "isatty", lambda: False)())
        else:
            show = bool(enabled)
        self.enabled = show
        self._start = _time.perf_counter()
        self._bar = None
        if show:
            self._bar = tqdm(total=self.total, initial=self.initial, unit=unit, desc=desc,
                             file=sys.stderr if file is None else file, dynamic_ncols=True,
                             leave=True)

    @property
    def elapsed(self) -> float:
        """Seconds since the bar was made [s]."""
        return _time.perf_counter() - self._start

    @property
    def eta(self) -> float:
        """Estimated seconds left, from the rate since the bar was made [s]; NaN before any new
        unit is done, 0 once ``n >= total``."""
        return self._eta(self.elapsed)

    def _eta(self, elapsed: float) -> float:
        if self.n >= self.total:
            return 0.0
        new = self.n - self.initial
        if new <= 0:
            return math.nan
        return elapsed / new * (self.total - self.n)

    def update_to(self, n: int) -> None:
        """Set the count of units done to ``n`` (absolute) and redraw / call back."""
        self.n = int(n)
        if self.callback is not None:
            elapsed = self.elapsed
            self.callback(self.n, self.total, elapsed, self._eta(elapsed))
        elif self._bar is not None:
            self._bar.update(self.n - self._bar.n)

    def close(self) -> None:
        """Finish the bar (a final redraw and a newline); safe to call twice."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress_bar(total: int, enabled: bool | None | Callable = None, *, unit: str = "it",
                 desc: str | None = None, initial: int = 0, file=None) -> ProgressBar:
    """A progress bar over ``total`` units (a context manager; see the module docstring).

    Parameters
    ----------
    total : int
        Units in the whole job [-].
    enabled : bool, None or callable
        The user's ``progress=`` argument: None shows the bar when stderr (or ``file``) is a
        terminal, True/False force it on/off, a callable gets ``(done, total, elapsed_s, eta_s)``
        on every update instead of a bar.
    unit : str
        Name of one unit in the bar ("frame", "point").
    desc : str or None
        Label in front of the bar.
    initial : int
        Units already done when the bar starts (a resumed job); the ETA counts only new ones.
    file : text stream or None
        Where the bar is drawn (default: ``sys.stderr``).
    """
    return ProgressBar(total, enabled, unit=unit, desc=desc, initial=initial, file=file)
