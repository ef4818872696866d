"""Examples that cannot rot: the README's Python example runs as written, and so does every
``>>>`` example in the package's docstrings."""

from __future__ import annotations

import doctest
import importlib
import os
import pkgutil
import re
import subprocess
import sys

import taichi_grains

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def readme_python_blocks() -> list[str]:
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        return re.findall(r"^```python\n(.*?)^```", fh.read(), flags=re.MULTILINE | re.DOTALL)


def test_the_readme_example_runs_as_written(tmp_path):
    (block,) = readme_python_blocks()  # one example, the ten lines
    script = tmp_path / "readme_example.py"
    script.write_text(block, encoding="utf-8")
    # This checkout's package, whatever else is installed; in a fresh folder (it writes run.h5).
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([ROOT, os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert "period" in proc.stdout and "Kinks of the f_d/3" in proc.stdout  # the two summaries
    assert (tmp_path / "run.h5").stat().st_size > 0


def package_modules() -> list[str]:
    """Every module of the package but ``__main__`` (importing it runs the command line)."""
    names = [taichi_grains.__name__]
    for info in pkgutil.walk_packages(taichi_grains.__path__, taichi_grains.__name__ + "."):
        if not info.name.endswith(".__main__"):
            names.append(info.name)
    return names


def test_the_docstring_examples_run():
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    examples = 0
    for name in package_modules():
        module = importlib.import_module(name)
        for test in finder.find(module, name):
            examples += len(test.examples)
            runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {examples} docstring examples failed"
    assert result.attempted == examples
