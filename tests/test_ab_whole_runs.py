"""benchmarks/ab_whole_runs.py: two checkouts side by side (its report, not its timings)."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "benchmarks", "ab_whole_runs.py")


def _run(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=600)


@pytest.mark.validation  # a benchmark tool: whole runs of two checkouts
def test_a_checkout_against_itself_loads_that_checkout_and_computes_the_same_counters():
    done = _run("--a", ROOT, "--b", ROOT, "--rounds", "2", "--runs", "1", "--duration", "0.02")
    assert done.returncode == 0, done.stderr
    out = done.stdout
    # Each process imported the checkout it was given, in alternating order.
    assert out.count(os.path.join(ROOT, "taichi_grains", "__init__.py")) == 4
    assert "round 1 A" in out and "round 2 B" in out
    assert out.index("round 1 A") < out.index("round 1 B")
    assert out.index("round 2 B") < out.index("round 2 A")
    assert "B / A = " in out
    assert "counters (steps, list builds, pair impacts): the same" in out


def test_a_folder_that_is_not_a_checkout_is_refused_by_name(tmp_path):
    done = _run("--a", str(tmp_path), "--b", ROOT, "--duration", "0.02")
    assert done.returncode != 0
    assert "--a" in done.stderr and "is not a checkout" in done.stderr


def test_bad_counts_are_refused_with_the_rule():
    done = _run("--a", ROOT, "--b", ROOT, "--rounds", "0")
    assert done.returncode != 0 and "--rounds = 0 is invalid: it must be >= 1" in done.stderr
