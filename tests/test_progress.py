"""The one progress bar (taichi_grains.progress, over tqdm): on, off, headless, callbacks."""

from __future__ import annotations

import io
import math

import pytest

from taichi_grains.progress import ProgressBar, progress_bar


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_enabled_bar_draws_counts_with_tqdm():
    out = io.StringIO()  # headless: not a terminal, but forced on
    with progress_bar(10, True, unit="frame", desc="simulate", file=out) as bar:
        assert isinstance(bar, ProgressBar) and bar.enabled
        bar.update_to(3)
        bar.update_to(10)
    text = out.getvalue()
    assert "simulate" in text and "10/10" in text and "frame" in text
    assert "100%" in text  # tqdm's format, not a hand-written bar
    bar.close()  # closing twice is harmless


def test_disabled_and_default_headless_bars_write_nothing(capsys):
    with progress_bar(5, False) as bar:
        bar.update_to(5)
    assert not bar.enabled and bar.n == 5
    out = io.StringIO()
    with progress_bar(5, None, file=out) as bar:  # None: only on a terminal
        bar.update_to(2)
    assert out.getvalue() == "" and not bar.enabled
    assert capsys.readouterr().err == ""
    tty = _Terminal()
    with progress_bar(5, None, file=tty) as bar:
        bar.update_to(2)
    assert bar.enabled and "2/5" in tty.getvalue()


def test_callback_gets_done_total_elapsed_and_eta(capsys):
    calls = []
    with progress_bar(10, lambda *a: calls.append(a), initial=2) as bar:
        bar.update_to(2)    # resumed work only: no rate yet
        bar.update_to(6)
        bar.update_to(10)
    assert [c[:2] for c in calls] == [(2, 10), (6, 10), (10, 10)]
    assert math.isnan(calls[0][3])
    assert calls[1][3] > 0 and calls[1][2] > 0
    # ETA from the new units only: 4 done in elapsed, 4 left -> about the same time again.
    assert calls[1][3] == pytest.approx(calls[1][2], rel=1e-12)
    assert calls[2][3] == 0
    assert capsys.readouterr().err == ""
