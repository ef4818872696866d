"""Sphinx configuration of the taichi_grains reference site.

Build (warnings are errors): ``pip install -e ".[docs]"``, then
``python -m sphinx -W -b html docs docs/_build/html``; ``tests/test_docs.py`` builds it too.

The Markdown pages of ``docs/`` are read by myst-parser, the numpydoc-style docstrings by
napoleon; ``api/`` lists every public name through autosummary (its stubs are generated into
``api/generated/``); ``cli.md`` is generated from the argparse parser by sphinx-argparse. The
gallery is sphinx-gallery over the scene scripts, none of which runs here: each page shows a
scene's docstring and code with its committed render from ``renders/`` (``SCENES`` below names
them), prepared by ``prepare_gallery`` from a copy of ``scenes/`` that gets the title and the
figures sphinx-gallery needs.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)  # document this tree's package, also where another one is installed

import taichi_grains  # noqa: E402

project = "taichi_grains"
author = "The taichi_grains authors"
copyright = "2026, The taichi_grains authors"
release = taichi_grains.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
]

root_doc = "index"
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_gallery_src", "**.ipynb_checkpoints"]
templates_path = []

# MyST: GitHub-style heading anchors, so the pages' links (model.md#rest-rule) work on GitHub and
# here alike.
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]

# Docstrings are numpydoc style.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": True, "member-order": "bysource",
                           "exclude-members": "__init__"}
autodoc_typehints = "description"
autodoc_preserve_defaults = True
# The docstrings name types in words ("SimulationConfig", "float or None", "array (F, N)"):
# those are read as text, not as cross-references that must resolve.
nitpicky = False

smartquotes = False  # "--quick" stays two hyphens

html_theme = "furo"
html_title = f"taichi_grains {release}"
html_static_path = []
html_show_sourcelink = False

# ----------------------------------------------------------------------------- scene gallery
SCENES = {
    # script stem: (page title, committed renders shown on its page, in renders/)
    "fig1_snapshots": ("Fig. 1: snapshots of a dry and a wet layer",
                       ("fig1_snapshots.png", "fig1_snapshots_closure.png")),
    "fig2_spectra": ("Fig. 2: spectra of the c.m. height around the period-tripling band", ()),
    "fig3_stability_diagram": ("Fig. 3: stability diagram in the (f, Γ) plane",
                               ("fig3_stability.png", "fig3_stability_closure.png")),
    "fig4_parameter_study": ("Fig. 4: the period-tripling range against f, N, St_c, e_inf",
                             ("fig4_parameter_study.png", "fig4_parameter_study_closure.png")),
    "fig5_time_space": ("Fig. 5: time-space plots with the kink fronts",
                        ("fig5_time_space.png", "fig5_time_space_closure.png")),
    "fig6_temperature": ("Fig. 6: the rescaled granular temperature", ()),
    "kink_scan": ("Period tripling and kinks along Γ", ("kink_scan.png",)),
    "layer_3d": ("Beyond the paper: kink lines in a wide layer of spheres",
                 ("layer_3d_dry_closure.png", "layer_3d_wet_closure.png")),
    "model_closure": ("The closure study",
                      ("model_closure_temperatures.png", "model_closure_predictions.png")),
    "paper": ("The whole paper in one command", ()),
    "paper_comparison": ("The numbers to compare with the paper", ()),
    "thin_cell": ("The paper's thin cell: spheres as a closure member",
                  ("thin_cell_temperatures.png",)),
    "video": ("A video of one run", ()),
}
"""Every scene script, its gallery title and its committed renders (tests/test_docs.py checks
that each script of scenes/ is here and each render exists)."""

SCENE_REPORTS = {
    "kink_scan": "kink_scan.md",
    "layer_3d": "layer_3d.md",
    "model_closure": "model_closure.md",
    "paper": "paper_timing.md",
    "paper_comparison": "paper_comparison.md",
    "thin_cell": "thin_cell.md",
}
"""The committed Markdown report a scene writes, linked from its page."""

GALLERY_SRC = os.path.join(HERE, "_gallery_src")


def _literal_blocks(doc: str) -> str:
    """The docstring with its indented blocks (command lines) as literal blocks, not quotes."""
    paragraphs = doc.split("\n\n")
    out = []
    for i, para in enumerate(paragraphs):
        indented = all(line.startswith("    ") for line in para.splitlines() if line.strip())
        if indented and i and not out[-1].rstrip().endswith("::"):
            out.append("::")
        out.append(para)
    return "\n\n".join(out)


def _scene_page(stem: str, source: str) -> str:
    """The scene script with the module docstring sphinx-gallery renders: a title, the original
    docstring, and the committed renders (the script itself does not run in the docs build)."""
    title, renders = SCENES[stem]
    module = ast.parse(source)
    doc = ast.get_docstring(module, clean=False) or ""
    first = module.body[0]
    lines = source.splitlines(keepends=True)
    body = "".join(lines[first.end_lineno:])
    parts = [title, "=" * len(title), "", _literal_blocks(doc.strip()), "",
             f"Run it with ``python scenes/{stem}.py`` (``--quick`` for a smoke test into"
             " ``renders/quick/``). This page does not run it."]
    if renders:
        parts += ["", "The figures below are the committed renders in ``renders/``:"]
        for name in renders:
            parts += ["", f".. image:: /../renders/{name}", f"   :alt: renders/{name}"]
    else:
        parts += ["", "No render of it is committed; the script writes its figure or video"
                      " into ``renders/`` (or ``renders/quick/``)."]
    if stem in SCENE_REPORTS:
        parts += ["", f"Its report: ``renders/{SCENE_REPORTS[stem]}``."]
    header = '"""' + "\n".join(parts).replace('"""', r"\"\"\"") + '\n"""\n'
    thumb = (f"# sphinx_gallery_thumbnail_path = '../renders/{renders[0]}'\n" if renders
             else "")
    return header + thumb + body


def prepare_gallery() -> None:
    """Copy scenes/ into _gallery_src/ as sphinx-gallery wants it: a header, and each script
    with its title and renders in the docstring."""
    shutil.rmtree(GALLERY_SRC, ignore_errors=True)
    os.makedirs(GALLERY_SRC)
    with open(os.path.join(GALLERY_SRC, "GALLERY_HEADER.rst"), "w", encoding="utf-8") as fh:
        fh.write("Gallery of the scenes\n=====================\n\n"
                 "One script per figure or study of the paper, in ``scenes/``. Each page shows"
                 " the script and, where one is committed, its render at the paper's full"
                 " length; none of them runs while the documentation is built.\n")
    for stem in SCENES:
        with open(os.path.join(ROOT, "scenes", f"{stem}.py"), encoding="utf-8") as fh:
            source = fh.read()
        with open(os.path.join(GALLERY_SRC, f"{stem}.py"), "w", encoding="utf-8") as fh:
            fh.write(_scene_page(stem, source))


prepare_gallery()

sphinx_gallery_conf = {
    "examples_dirs": [GALLERY_SRC],
    "gallery_dirs": ["gallery"],
    "filename_pattern": r"^$",  # run no script
    "plot_gallery": "False",
    "ignore_pattern": r"^_",
    "download_all_examples": False,
    "notebook_extensions": set(),  # scripts with command lines, not notebooks
    "write_computation_times": False,
    "show_signature": False,
    "show_memory": False,
    "line_numbers": False,
    "remove_config_comments": True,
    "image_scrapers": (),
    "reset_modules": (),
    "backreferences_dir": None,
    "doc_module": (),
    "within_subsection_order": "FileNameSortKey",
}


# ------------------------------------------------------------- links to files outside docs/
# The pages link files of the repository outside docs/ (../renders/kink_scan.md,
# ../CHANGELOG.md), which is right on GitHub; here CHANGELOG.md is the changelog page, and any
# other such file becomes a download of the file itself.
OUTSIDE_PAGES = {os.path.join(ROOT, "CHANGELOG"): "changelog"}


def _outside_links(app, doctree) -> None:
    from sphinx import addnodes

    for node in list(doctree.findall(addnodes.pending_xref)):
        target = node.get("reftarget", "")
        if node.get("refdomain") != "doc" or not os.path.isabs(target):
            continue
        if target in OUTSIDE_PAGES:
            node["reftarget"] = OUTSIDE_PAGES[target]
            continue
        here = os.path.dirname(app.env.doc2path(app.env.docname))
        matches = [p for p in (target + ".md", target + ".rst") if os.path.isfile(p)]
        if not matches:
            continue  # left to myst, which warns: a broken link stays an error
        download = addnodes.download_reference(
            "", "", *node.children, refdomain=None, reftype="myst", refexplicit=True,
            reftarget=os.path.relpath(matches[0], here), refdoc=app.env.docname,
            classes=["xref", "download", "myst"])
        node.replace_self(download)


# ------------------------------------------------------------------ docstrings as plain text
# Some docstrings write absolute values as |v| (21 lines, in laws.py, trajectory.py, analysis/
# and reference/), which reStructuredText reads as substitution references: an error. Until they
# are written as ``|v|`` or :math:`|v|`, every "|" outside an inline literal is escaped here; no
# docstring uses substitutions or tables. (Drop this hook once the docstrings are fixed.)
_LITERAL = re.compile(r"(``.+?``)")


def _escape_bars(app, what, name, obj, options, lines) -> None:
    for i, line in enumerate(lines):
        if "|" in line:
            parts = _LITERAL.split(line)
            lines[i] = "".join(p if p.startswith("``") else p.replace("|", r"\|")
                               for p in parts)


def setup(app):
    # Before the environment collects downloads (doctree-read handlers run in priority order).
    app.connect("doctree-read", _outside_links, priority=100)
    app.connect("autodoc-process-docstring", _escape_bars)
