import numpy as np
import pytest

import taichi_grains as tg

try:  # Property tests (tests/test_properties_*.py); hypothesis is in the "test" extra.
    from hypothesis import HealthCheck, settings
except ImportError:  # pragma: no cover - the property tests skip themselves then
    settings = None
else:
    # Deterministic in CI (derandomize: the same examples every run) and no .hypothesis
    # database written into the repo. "default": few examples, for the default suite;
    # "validation": the wider search of `pytest -m validation` tests (they pick it themselves
    # with @settings(parent=settings.get_profile("validation"))). HYPOTHESIS_PROFILE=...
    # chooses another profile for a whole run.
    _common = dict(deadline=None, derandomize=True, database=None,
                   suppress_health_check=[HealthCheck.too_slow,
                                          HealthCheck.function_scoped_fixture],
                   print_blob=True)
    settings.register_profile("default", max_examples=60, **_common)
    settings.register_profile("validation", max_examples=600, **_common)
    import os as _os

    settings.load_profile(_os.environ.get("HYPOTHESIS_PROFILE", "default"))

D = 0.8e-3  # paper diameter [m]


@pytest.fixture(scope="session", autouse=True)
def cpu_backend():
    """Initialise the CPU reference backend once for the whole session (tests run on CPU)."""
    yield


@pytest.fixture(scope="session", autouse=True)
def keep_prepared_engines():
    """Keep up to 32 prepared engines per test process instead of the library's 4: the tests
    run many geometries in turn, and preparing an engine's kernel costs seconds (Taichi's
    Python-side transform runs even when the compiled kernel comes from the offline cache)."""
    from taichi_grains.simulation import driver

    before = driver.ENGINE_CACHE_SIZE
    driver.ENGINE_CACHE_SIZE = 32
    yield
    driver.ENGINE_CACHE_SIZE = before


@pytest.fixture(scope="module", autouse=True)
def fresh_taichi_per_test_file():
    """Start Taichi afresh before each test file, so that the kernels a file prepares get the
    same offline-cache keys in every run. Taichi's key of a kernel includes the ids of the
    fields' SNodes and SNode trees, which count up through a process's life: the same geometry
    prepared after other engines gets new keys, misses the cache and is compiled again (about
    10 s instead of 3 s; docs/performance.md, trap 16). With one file's tests on one worker, in
    file order (``--dist loadfile``), and a fresh start here, each file prepares its engines
    from the same ids every run (scenes that start Taichi with other threads included)."""
    from taichi_grains.engine import backend

    if backend.finalize():
        backend.init()  # the library's defaults; the file's own kernels run on it
    yield


def gas_config(**changes):
    """A gravity-free still box of 20 d x 14 d, shared by most engine tests (one compile)."""
    base = dict(n_particles=2, width=20 * D, height=14 * D, gamma=0.0, gravity=0.0,
                frequency=70.0, frames_per_cycle=1000, duration=2e-3,
                restitution=tg.ConstantRestitution(1.0), rest_velocity=0.0)
    base.update(changes)
    return tg.SimulationConfig(**base)


def periodic_distances(pos, width, height=None):
    """All pair distances with the x (and optionally z) minimum image -> (N, N)."""
    d = pos[:, None, :] - pos[None, :, :]
    d[..., 0] -= width * np.round(d[..., 0] / width)
    if height is not None:
        d[..., 1] -= height * np.round(d[..., 1] / height)
    return np.hypot(d[..., 0], d[..., 1])


@pytest.fixture(autouse=True)
def restore_the_sigint_handler(request):
    """Give every test Python's SIGINT handling, whatever the process inherited. A suite started
    as a background job of a non-interactive shell (``cmd &``) inherits SIGINT ignored
    (POSIX: such jobs ignore SIGINT and SIGQUIT), which Python keeps and ``signal.getsignal``
    does not report; the Ctrl-C tests then see no KeyboardInterrupt, and the children they start
    ignore SIGINT too (found 2026-12-20: four Ctrl-C tests failed in CI runs started with
    ``&``, and passed in the foreground). So each test starts with SIGINT unblocked and
    Python's own handler installed again (``signal.signal`` re-installs it at the C level); a
    test that leaves another Python handler gets a warning naming it, and the handler it found
    back."""
    import signal
    import threading
    import warnings

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
        warnings.warn(f"SIGINT was blocked before {request.node.nodeid}; unblocked",
                      stacklevel=1)
    before = signal.getsignal(signal.SIGINT)
    if before in (signal.SIG_IGN, None):
        before = signal.default_int_handler  # what an interactive Python has
    signal.signal(signal.SIGINT, before)  # Python's C-level handler, whatever came before
    yield
    after = signal.getsignal(signal.SIGINT)
    if after is not before:
        signal.signal(signal.SIGINT, before)
        warnings.warn(f"{request.node.nodeid} left the SIGINT handler {after!r} (was"
                      f" {before!r}); restored", stacklevel=1)
