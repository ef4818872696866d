"""Smoke tests of the scene scripts: each runs with --quick into a temporary directory and must
write non-empty, well-formed outputs (PNG / MP4 / Markdown / JSON).

The scenes run one after another in this test process, through each script's ``main(argv)``,
the way ``scenes/paper.py`` runs them: they share the imports and the prepared engines (a
subprocess per scene paid ~2 s of imports and ~3 s per engine again). ``paper.py`` itself, the
newcomer's command, runs as a subprocess. Some scenes get fewer seeds or Gamma values than their
defaults to keep the whole module under ~2 minutes.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import faulthandler
import importlib
import importlib.util
import io
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, "scenes")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# Never a time limit on a test's speed (the machines are shared and noisy): a scene that hangs
# is stopped by a watchdog instead, the subprocess timeout or, in process, faulthandler, which
# prints every thread's stack and ends the worker after HANG_SECONDS.
HANG_SECONDS = 600


def run_script(name: str, *args: str) -> subprocess.CompletedProcess:
    """``python scenes/<name> <args>`` headless, in a subprocess; it must exit 0."""
    proc = subprocess.run([sys.executable, os.path.join(SCENES, name), *args], cwd=ROOT,
                          env=dict(os.environ, MPLBACKEND="Agg"), capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return proc


def run_main(name: str, *args: str) -> SimpleNamespace:
    """``scenes/<name>``'s ``main(args)`` in this process (as ``paper.py`` runs the scenes); it
    must return 0 or None. Returns its standard output as ``.stdout``."""
    if SCENES not in sys.path:
        sys.path.insert(0, SCENES)  # the scenes import their _common
    main = importlib.import_module(name.removesuffix(".py")).main
    out = io.StringIO()
    faulthandler.dump_traceback_later(HANG_SECONDS, exit=True)
    try:
        with contextlib.redirect_stdout(out):
            rc = main(list(args))
    finally:
        faulthandler.cancel_dump_traceback_later()
        sys.stdout.write(out.getvalue()[-3000:])  # pytest shows it if the scene failed
    assert rc in (None, 0), f"{name} returned {rc}:\n{out.getvalue()[-3000:]}"
    return SimpleNamespace(stdout=out.getvalue())


def run_scene(name: str, out_dir, *extra: str) -> SimpleNamespace:
    proc = run_main(name, "--quick", "--out-dir", str(out_dir), *extra)
    assert "wrote" in proc.stdout and "finished in" in proc.stdout, proc.stdout
    return proc


def run_sweep_scene(name: str, out_dir, *extra: str) -> SimpleNamespace:
    """``run_scene`` for Figs. 3 and 4, whose output option is ``--out`` (and which print no
    ``finished in``): ``--quick``, exit 0."""
    proc = run_main(name, "--quick", "--out", str(out_dir), *extra)
    assert "wrote" in proc.stdout, proc.stdout
    return proc


def test_every_scene_runs_main_as_a_command():
    """The scenes run in process here, so their command-line wiring is checked apart: each
    script ends with ``if __name__ == "__main__":`` calling its ``main`` (read, not run)."""
    scripts = sorted(f for f in os.listdir(SCENES) if f.endswith(".py") and f != "_common.py")
    assert len(scripts) >= 13
    for script in scripts:
        with open(os.path.join(SCENES, script), encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        last = tree.body[-1]
        assert isinstance(last, ast.If) and ast.unparse(last.test) == "__name__ == '__main__'", \
            script
        calls = [n.func.id for n in ast.walk(last) if isinstance(n, ast.Call)
                 and isinstance(n.func, ast.Name)]
        assert "main" in calls, script
        assert any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body), script


ADAPTIVE_ROLES = {"coarse", "refine", "hint", "end", "flicker"}


def assert_adaptive_table(stem):
    """The table at ``stem`` is a finished adaptive sweep's, every row with its role."""
    from taichi_grains.adaptive import AdaptiveResult

    result = AdaptiveResult.load(stem)
    assert result.rows and result.complete
    assert all(r["adaptive_role"] in ADAPTIVE_ROLES for r in result.rows)
    assert all(r["status"] == 0 for r in result.rows)
    return result


def assert_png(path):
    assert os.path.isfile(path), f"{path} missing"
    assert os.path.getsize(path) > 1000, f"{path} is (nearly) empty"
    with open(path, "rb") as fh:
        assert fh.read(8) == PNG_MAGIC, f"{path} is not a PNG"


def assert_mp4(path):
    assert os.path.isfile(path), f"{path} missing"
    assert os.path.getsize(path) > 1000, f"{path} is (nearly) empty"
    with open(path, "rb") as fh:
        head = fh.read(12)
    assert head[4:8] == b"ftyp", f"{path} is not an MP4 (header {head!r})"


def test_fig1_snapshots(tmp_path):
    proc = run_scene("fig1_snapshots.py", tmp_path)
    assert_png(tmp_path / "fig1_snapshots.png")
    assert "frame" in proc.stdout


def test_fig2_spectra(tmp_path):
    proc = run_scene("fig2_spectra.py", tmp_path, "--lower", "22", "24", "--upper", "34")
    assert_png(tmp_path / "fig2a_spectra_lower.png")
    assert_png(tmp_path / "fig2b_spectra_upper.png")
    assert proc.stdout.count("-> period") == 3  # classify_period summary per Gamma


def test_fig5_time_space(tmp_path):
    run_scene("fig5_time_space.py", tmp_path)
    assert_png(tmp_path / "fig5_time_space.png")


def test_fig6_temperature(tmp_path):
    proc = run_scene("fig6_temperature.py", tmp_path, "--seeds", "1", "2")
    assert_png(tmp_path / "fig6_temperature.png")
    assert "T~_dry" in proc.stdout and "T~_wet" in proc.stdout


def test_video(tmp_path):
    run_scene("video.py", tmp_path, "--every", "5", "--width-px", "640")
    assert_mp4(tmp_path / "video_wet.mp4")


def test_paper_comparison(tmp_path):
    run_scene("paper_comparison.py", tmp_path, "--seeds", "1", "2", "--et-seeds", "1")
    md = tmp_path / "paper_comparison.md"
    js = tmp_path / "paper_comparison.json"
    assert md.is_file() and md.stat().st_size > 500
    text = md.read_text()
    assert "T~_dry" in text and "T~_wet" in text and "e_t" in text
    doc = json.loads(js.read_text())
    assert doc["mode"] == "quick"
    for key in ("dry_et1", "wet_et1", "dry_et0.9", "wet_et0.9", "dry_et0.5", "wet_et0.5"):
        assert doc["summary"][key]["T"]["n"] >= 1, key
    assert doc["summary"]["dry_et1"]["T"]["n"] == 2


@pytest.mark.validation  # the closure model's variants of scenes the default suite runs
def test_fig1_and_fig5_closure_model(tmp_path):
    run_scene("fig1_snapshots.py", tmp_path, "--model", "closure")
    run_scene("fig5_time_space.py", tmp_path, "--model", "closure")
    assert_png(tmp_path / "fig1_snapshots_closure.png")
    assert_png(tmp_path / "fig5_time_space_closure.png")
    assert not (tmp_path / "fig1_snapshots.png").exists()  # the stated figure is untouched


def test_paper_one_command_resumes_finished_parts(tmp_path):
    args = ("--quick", "--only", "fig6", "--out-dir", str(tmp_path))
    run_script("paper.py", *args)
    timing = (tmp_path / "paper_timing.md").read_text()
    assert "Fig. 6 temperature" in timing and "QUICK" in timing
    assert_png(tmp_path / "fig6_temperature.png")
    # The report names folders as the repository sees them, never this machine's paths.
    report = timing + (tmp_path / "paper_timing.json").read_text()
    assert str(tmp_path) not in report and "/tmp" not in report
    assert "--out-dir OUT" in timing and "OUT: a folder outside the repository" in timing
    outputs = json.loads((tmp_path / "paper_timing.json").read_text())["parts"]["fig6"]["outputs"]
    assert outputs and all("OUT/fig6_temperature" in line for line in outputs)
    assert "finished before" in run_script("paper.py", *args).stdout


def test_reports_name_paths_relative_to_the_repository(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(SCENES)
    common = importlib.import_module("_common")
    inside = os.path.join(ROOT, "renders", "quick", "x.npz")
    assert common.repo_relative(inside, "OUT") == "renders/quick/x.npz"
    assert common.repo_relative(os.path.join(ROOT, "renders"), "OUT") == "renders"
    assert common.repo_relative(str(tmp_path / "x.npz"), "x.npz") == "x.npz"
    assert common.repo_relative(os.path.dirname(ROOT), "OUT") == "OUT"


def test_kink_scan_quick(tmp_path):
    run_main("kink_scan.py", "--quick", "--out-dir", str(tmp_path))
    assert_png(tmp_path / "kink_scan.png")
    text = (tmp_path / "kink_scan.md").read_text()
    assert "stated: periods" in text and "closure: periods" in text
    assert text.count("\n| 2") + text.count("\n| 3") == 2  # the two quick Gamma rows


def test_fig3_quick_adaptive(tmp_path):
    from taichi_grains.adaptive import grid_runs

    proc = run_sweep_scene("fig3_stability_diagram.py", tmp_path, "--adaptive")
    assert_png(tmp_path / "fig3_stability_quick.png")  # the figure keeps its name
    result = assert_adaptive_table(tmp_path / "fig3_stability_adaptive_quick")
    assert result.line_keys == ["frequency"] and len(result.grid["gamma"]) == 15  # 5 ... 40
    assert result.n_runs < grid_runs(result)
    assert result.adaptive["strategy"] == "staggered"  # the scene's default
    assert not (tmp_path / "fig3_stability_quick.csv").exists()  # no full-grid table
    assert "period 3 edges per f" in proc.stdout


def test_fig4_quick_adaptive(tmp_path):
    import taichi_grains as tg

    run_sweep_scene("fig4_parameter_study.py", tmp_path, "--adaptive")
    assert_png(tmp_path / "fig4_parameter_study_quick.png")
    laws = {}
    for law in ("dry", "wet"):  # panel (a): one sweep per law, lines = frequencies
        result = assert_adaptive_table(tmp_path / f"fig4_a_{law}_adaptive_quick")
        assert result.line_keys == ["frequency"]
        laws[law] = type(result.base_config.restitution)
    assert laws == {"dry": tg.DryRestitution, "wet": tg.WetRestitution}
    for panel, key in (("b", "n_particles"), ("c", "restitution"), ("d", "restitution")):
        assert assert_adaptive_table(tmp_path / f"fig4_{panel}_adaptive_quick").line_keys == [key]
    assert not list(tmp_path.glob("fig4_?_quick.csv"))  # no full-grid table


def test_paper_runs_fig3_adaptive_and_fig4_on_its_grid_by_default():
    # Fig. 4's adaptive sweep misses one-point and fast-moving bands (docs/performance.md), so
    # the one command runs its full grid unless asked.
    spec = importlib.util.spec_from_file_location("paper_scene", os.path.join(SCENES, "paper.py"))
    paper = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(paper)
    default = argparse.Namespace(full_grid=False, adaptive_fig4=False)
    assert paper.adaptive_parts(default) == ("fig3",)
    assert paper.adaptive_parts(argparse.Namespace(full_grid=True, adaptive_fig4=False)) == ()
    assert paper.adaptive_parts(argparse.Namespace(full_grid=False, adaptive_fig4=True)) == (
        "fig3", "fig4")


@pytest.mark.validation  # paper.py's Fig. 3/4 parts; its resume test stays in the default suite
def test_paper_runs_figs_3_and_4_adaptive_unless_full_grid(tmp_path):
    args = ("--quick", "--only", "fig3", "--out-dir", str(tmp_path))
    run_script("paper.py", *args)
    assert "fig3_stability_diagram.py --quick" in (tmp_path / "paper_timing.md").read_text()
    assert "--adaptive" in (tmp_path / "paper_timing.md").read_text()
    assert (tmp_path / "fig3_stability_adaptive_quick.csv").is_file()
    assert "finished before" in run_script("paper.py", *args).stdout
    # The other mode is not "finished before": it runs the full grid into its own table.
    proc = run_script("paper.py", *args, "--full-grid")
    assert "finished before" not in proc.stdout
    assert (tmp_path / "fig3_stability_quick.csv").is_file()
    assert "--adaptive" not in (tmp_path / "paper_timing.md").read_text()


def test_model_closure_quick_scores_and_predicts(tmp_path):
    run_main("model_closure.py", "--quick", "--out-dir", str(tmp_path))
    doc = json.loads((tmp_path / "model_closure.json").read_text())
    assert doc["meta"]["quick"] and len(doc["closures"]) == 2  # 2 tangential x 1 dry x 1 wet
    best = doc["closures"][0]
    assert best["passed"] >= doc["closures"][1]["passed"]
    assert set(best["checks"]) >= {"period 3 wet", "persistent kinks in wet",
                                   "no persistent kinks in dry"}
    assert doc["predictions"] and doc["predictions"][0]["st_c_e_inf"]["final_state_identical"]
    for name in ("model_closure.md", "model_closure_temperatures.png",
                 "model_closure_predictions.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert "QUICK" in (tmp_path / "model_closure.md").read_text()


def test_thin_cell_quick_scores_the_cell_and_ranks_it_with_the_2d_closures(tmp_path):
    run_main("thin_cell.py", "--quick", "--out-dir", str(tmp_path))
    doc = json.loads((tmp_path / "thin_cell.json").read_text())
    assert doc["meta"]["quick"] and doc["meta"]["depths"] == [1.25]
    assert {m["tangential"] for m in doc["members"]} == {"smooth, depth 1.25 d",
                                                         "mu=0.5,beta0=0.35, depth 1.25 d"}
    assert len(doc["closures"]) == 2 and all(c["geometry"] == "3D cell" for c in doc["closures"])
    geometries = {c["geometry"] for c in doc["merged_ranking"]}
    assert "3D cell" in geometries and "2D disks" in geometries  # renders/model_closure.json
    assert_png(tmp_path / "thin_cell_temperatures.png")
    assert "QUICK" in (tmp_path / "thin_cell.md").read_text()


def test_layer_3d_quick_maps_the_phase_over_the_floor(tmp_path):
    run_main("layer_3d.py", "--quick", "--out-dir", str(tmp_path))
    doc = json.loads((tmp_path / "layer_3d.json").read_text())
    assert set(doc["runs"]) == {"dry", "wet"}
    for run in doc["runs"].values():
        assert run["strips"] == 2 and run["config"]["depth"] == pytest.approx(8 * 0.8e-3)
        assert 0 < run["T_mean"] < 10
    for law in ("dry", "wet"):
        assert_png(tmp_path / f"layer_3d_{law}_closure.png")
