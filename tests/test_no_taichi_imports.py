"""The host side (config, trajectory, analysis, render) must work without Taichi
(docs/architecture.md)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import importlib
    import importlib.abc
    import pkgutil
    import sys

    class BlockTaichi(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "taichi" or name.startswith("taichi."):
                raise ImportError(f"taichi is blocked in this test (import of {name!r})")
            return None

    sys.meta_path.insert(0, BlockTaichi())
    for name in [m for m in sys.modules if m == "taichi" or m.startswith("taichi.")]:
        del sys.modules[name]

    import numpy as np

    import taichi_grains
    import taichi_grains.analysis
    import taichi_grains.render

    names = []
    for package in (taichi_grains.analysis, taichi_grains.render):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            importlib.import_module(info.name)
            names.append(info.name)
    assert len(names) >= 10, names

    config = taichi_grains.SimulationConfig(n_particles=3, duration=0.01)
    n = config.n_frames
    traj = taichi_grains.Trajectory(np.arange(n) * config.frame_interval,
                                    np.zeros((n, 3, 2)), np.zeros((n, 3, 2)), np.zeros(n), config)
    taichi_grains.analysis.com_height_of(traj)
    # The subpackages are reachable as attributes, lazily, without Taichi.
    import taichi_grains as tg
    assert tg.analysis.detect_kinks and tg.render.render_kink_map
    assert tg.reference.cooling_spin_ratio
    taichi_grains.analysis.rescaled_temperature_of(traj)
    assert "taichi" not in sys.modules
    print("ok", len(names))
""")


def test_host_side_imports_without_taichi():
    result = subprocess.run([sys.executable, "-c", SCRIPT], check=False, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.startswith("ok")
