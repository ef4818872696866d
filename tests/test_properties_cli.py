"""Property search (Hypothesis) over the command line (issue 24).

Random argument lists for ``python -m taichi_grains``: exit 0, or non-zero with one line of
error, never a traceback (an exception out of ``cli.main``). The engine is not started here:
a command that gets as far as starting it has accepted its arguments, and stops there
(``EngineWouldStart``). An output that cannot be written is refused before that.
"""

from __future__ import annotations

import pytest

from taichi_grains import cli

pytest.importorskip("hypothesis")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


class EngineWouldStart(Exception):
    """Raised instead of starting the engine: the arguments were accepted."""


@pytest.fixture
def no_engine(monkeypatch):
    def refuse(**options):
        raise EngineWouldStart(options)

    from taichi_grains.cli import simulate, sweep

    monkeypatch.setattr(simulate, "init_engine", refuse)
    monkeypatch.setattr(sweep, "init_engine", refuse)


def run_cli(argv, capsys):
    """(exit code or "engine", stdout, stderr) of ``cli.main(argv)``; any other exception
    propagates and fails the test (it would be a traceback)."""
    capsys.readouterr()
    try:
        code = cli.main(argv)
    except EngineWouldStart:
        code = "engine"
    except SystemExit as stop:  # argparse: --help, --version, or a refused flag
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_error_line(code, err):
    assert "Traceback" not in err
    if code not in (0, "engine"):
        lines = [line.strip() for line in err.splitlines() if "error" in line]
        assert len(lines) == 1, err
        assert err.strip().splitlines()[-1].strip() == lines[0], err  # the error is the last line


COMMANDS = ["simulate", "sweep", "analyse", "analyze", "render", "bogus", ""]
FLAGS = ["--out", "--config", "--n-particles", "--gamma", "--frequency", "--duration", "--dt",
         "--law", "--kappa", "--st-c", "--e-inf", "--e", "--mu", "--beta0", "--wall-mu",
         "--seed", "--placement", "--precision", "--periodic-z", "--no-periodic-z", "--grid",
         "--grid-file", "--frames", "--transient", "--threads", "--arch", "--compression",
         "--batch-size", "--no-progress", "--width", "--height", "--rest-velocity",
         "--frames-per-cycle", "--help", "--version", "--spectrum", "--frame", "-x", "--"]
VALUES = ["1", "0", "-1", "nan", "inf", "-inf", "1e400", "0.5", "abc", "", "none", "dry", "wet",
          "constant", "gamma=10,20", "gamma=", "=1", "seed=1,x", "bogus=1", "1:2:0", "::",
          "run.h5", "run.npz", "run.txt", "out", "/nonexistent/dir/run.h5", "/proc/run.h5",
          "lattice", "random", "f32", "gzip", "cuda", "cpu", "10**9", "717", "1e-300"]


@given(argv=st.lists(st.sampled_from(COMMANDS[:5]), min_size=1, max_size=1).flatmap(
    lambda cmd: st.lists(st.sampled_from(FLAGS) | st.sampled_from(VALUES), max_size=8).map(
        lambda rest: cmd + rest)) | st.lists(st.sampled_from(COMMANDS + FLAGS + VALUES),
                                             max_size=6))
def test_random_argument_lists_exit_cleanly(argv, capsys, no_engine):
    code, out, err = run_cli(argv, capsys)
    assert code in (0, 1, 2, 130, "engine"), (argv, code, err)
    assert_one_error_line(code, err)


# ----------------------------------------------------------------------------- unwritable out
def unwritable_paths(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    folder = tmp_path / "a_folder.h5"
    folder.mkdir()
    return [str(blocker / "run.h5"), str(blocker / "run.npz"), str(blocker / "sub" / "run.h5"),
            "/proc/run.h5", str(folder)]


def test_simulate_refuses_an_output_it_cannot_write_before_the_engine_starts(tmp_path, capsys,
                                                                            no_engine):
    """Before: the engine ran the first chunk (or, for .npz, the whole run) and then failed."""
    for out in unwritable_paths(tmp_path):
        code, _, err = run_cli(["simulate", "--n-particles", "5", "--width", "0.02",
                                "--duration", "0.01", "--out", out], capsys)
        assert code == 2, (out, code, err)
        assert_one_error_line(code, err)
        assert out in err and "cannot be written" in err, err


def test_sweep_refuses_an_output_it_cannot_write_before_the_engine_starts(tmp_path, capsys,
                                                                         no_engine):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    code, _, err = run_cli(["sweep", "--grid", "gamma=10,20", "--out", str(blocker / "t")],
                           capsys)
    assert code == 2 and "cannot be written" in err and str(blocker) in err, err


def test_simulate_to_file_refuses_an_unwritable_path_before_the_engine_starts(tmp_path,
                                                                             monkeypatch):
    import taichi_grains as tg
    from taichi_grains.simulation import driver, to_file

    monkeypatch.setattr(driver, "stream", lambda *a, **k: pytest.fail("the engine started"))
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    config = tg.SimulationConfig(n_particles=2, width=0.02, duration=0.01)
    with pytest.raises(tg.ConfigError, match="cannot be written"):
        to_file.simulate_to_file(config, blocker / "run.h5")


def test_a_writable_output_passes_the_check(tmp_path, capsys, no_engine):
    code, _, err = run_cli(["simulate", "--n-particles", "5", "--width", "0.02", "--duration",
                            "0.01", "--out", str(tmp_path / "new" / "run.h5")], capsys)
    assert code == "engine", err
    assert not list((tmp_path / "new").glob(".tmp-*"))  # the probe file is removed
