"""The reference site builds with warnings as errors, and it documents every public name.

``test_the_site_builds_with_warnings_as_errors`` runs the documented build (``python -m sphinx
-W -b html docs <dir>``) into a temporary folder; it is skipped only where Sphinx is not
installed (the ``test`` extra installs it). The other tests read files and need no Sphinx.
"""

from __future__ import annotations

import ast
import glob
import importlib
import inspect
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")
PUBLIC_MODULES = ("taichi_grains", "taichi_grains.analysis", "taichi_grains.render",
                  "taichi_grains.reference")


def public_names(module_name: str) -> list[str]:
    return list(importlib.import_module(module_name).__all__)


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("sphinx")
    out = tmp_path / "html"
    # Sphinx's plain "basic" theme here: furo's navigation tree, built again for each of the
    # ~140 pages, was 40 % of the build (cProfile, 2026-12-20); the pages, the references and
    # every warning are the same. The published site (docs/conf.py) is furo's.
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                           "html", "-D", "html_theme=basic", DOCS, str(out)], cwd=ROOT,
                          capture_output=True, text=True,
                          env=dict(os.environ, MPLBACKEND="Agg"), timeout=600)
    assert proc.returncode == 0, f"{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
    # The pages a reader looks for, with what they must hold.
    gallery = (out / "gallery" / "fig1_snapshots.html").read_text(encoding="utf-8")
    assert "_images/fig1_snapshots.png" in gallery and "fig1_snapshots_closure.png" in gallery
    assert 'class="highlight-Python' in gallery  # the script's code
    assert "sphx_glr_fig3_stability_diagram_thumb.png" in (
        out / "gallery" / "index.html").read_text(encoding="utf-8")
    sweep = (out / "api" / "generated" / "taichi_grains.sweep.html").read_text(encoding="utf-8")
    assert "base_config" in sweep and "executor" in sweep
    cli = (out / "cli.html").read_text(encoding="utf-8")
    assert all(command in cli for command in ("simulate", "sweep", "analyse", "render"))
    assert "Engine revisions" in (out / "changelog.html").read_text(encoding="utf-8")


def _attribute_docstring(name: str) -> str | None:
    """The docstring written under a module-level ``name = ...`` in the package, if any."""
    for path in glob.glob(os.path.join(ROOT, "taichi_grains", "**", "*.py"), recursive=True):
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        body = tree.body
        for node, after in zip(body, body[1:]):
            targets = (node.targets if isinstance(node, ast.Assign)
                       else [node.target] if isinstance(node, ast.AnnAssign) else [])
            if any(isinstance(t, ast.Name) and t.id == name for t in targets) and (
                    isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                return after.value.value
    return None


@pytest.mark.parametrize("module_name", PUBLIC_MODULES)
def test_every_public_name_has_a_docstring(module_name):
    module = importlib.import_module(module_name)
    undocumented = []
    for name in module.__all__:
        obj = getattr(module, name)
        if inspect.isclass(obj) or inspect.isroutine(obj):
            # Its own docstring: a class without one would show its base class's.
            doc = obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__
        else:
            doc = _attribute_docstring(name)  # data: the string written under it
        if not (doc and doc.strip()):
            undocumented.append(name)
    assert not undocumented, f"{module_name}: no docstring for {undocumented}"


def documented_names() -> dict[str, set[str]]:
    """The names each ``.. currentmodule::`` section of docs/api/*.rst lists in autosummary."""
    names: dict[str, set[str]] = {}
    for path in sorted(glob.glob(os.path.join(DOCS, "api", "*.rst"))):
        module = None
        in_summary = False
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                if m := re.match(r"\.\. currentmodule:: (\S+)", line):
                    module = m.group(1)
                elif line.startswith(".. autosummary::"):
                    in_summary = True
                elif in_summary and (m := re.match(r"   ([A-Za-z_][\w.]*)\s*$", line)):
                    names.setdefault(module, set()).add(m.group(1))
                elif in_summary and line.strip() and not line.startswith("   "):
                    in_summary = False
    return names


def test_every_public_name_is_in_the_api_reference_and_nothing_else():
    listed = documented_names()
    for module_name in PUBLIC_MODULES:
        public, shown = set(public_names(module_name)), listed.get(module_name, set())
        assert shown == public, (f"docs/api for {module_name}: missing {sorted(public - shown)},"
                                 f" not public {sorted(shown - public)}")


def gallery_scenes() -> dict:
    with open(os.path.join(DOCS, "conf.py"), encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "SCENES"
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError("docs/conf.py defines no SCENES")


def test_every_scene_is_in_the_gallery_with_renders_that_exist():
    scenes = gallery_scenes()
    scripts = {os.path.basename(p)[:-3] for p in glob.glob(os.path.join(ROOT, "scenes", "*.py"))
               if not os.path.basename(p).startswith("_")}
    assert set(scenes) == scripts
    for stem, (title, renders) in scenes.items():
        assert title, stem
        for name in renders:
            assert os.path.isfile(os.path.join(ROOT, "renders", name)), (stem, name)

