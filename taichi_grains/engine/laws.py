"""Restitution laws as one Taichi function; the NumPy twins are in ``taichi_grains.laws``.

The law is evaluated from ``(kind, p0, p1, p2)`` as packed by ``law.kernel_parameters``:

* KIND_CONSTANT: e = p0
* KIND_DRY:      e = 1 - p0 v^(1/5)                       (p0 = kappa)
* KIND_WET:      St = p0 v; e = p2 (1 - p1/St) if St >= p1 else 0   (p0 = rho d/(9 eta),
                 p1 = St_c, p2 = e_inf; paper Eq. 1)

clamped to [0, 1], with ``v`` the normal approach speed [m/s]. ``impact_restitution`` adds the
rest rule (docs/model.md#rest-rule): impacts slower than the rest velocity get e = 0.
"""

import taichi as ti

from ..laws import KIND_CONSTANT, KIND_DRY


@ti.func
def restitution(kind: ti.i32, p0: ti.f64, p1: ti.f64, p2: ti.f64, v: ti.f64) -> ti.f64:
    e = 0.0
    if kind == KIND_CONSTANT:
        e = p0
    elif kind == KIND_DRY:
        e = 1.0 - p0 * ti.pow(v, 0.2)
    else:
        st = p0 * v
        if st >= p1 and st > 0.0:
            e = p2 * (1.0 - p1 / st)
    return ti.min(ti.max(e, 0.0), 1.0)


@ti.func
def impact_restitution(law, vn, v_rest):
    """e_n [-] of an impact at normal speed ``vn`` [m/s] for ``law`` (a ``params.LawParams``),
    0 below the rest velocity ``v_rest`` [m/s]."""
    e = restitution(law.kind, law.p0, law.p1, law.p2, vn)
    if vn < v_rest:
        e = 0.0
    return e


def evaluate(kind: int, p0: float, p1: float, p2: float, speeds):
    """Evaluate the Taichi law at ``speeds`` [m/s] -> e (NumPy array); used by the tests."""
    import numpy as np

    v = np.ascontiguousarray(speeds, dtype=np.float64).ravel()
    out = np.empty_like(v)

    @ti.kernel
    def run(vin: ti.types.ndarray(), eout: ti.types.ndarray(), k: ti.i32, a: ti.f64, b: ti.f64,
            c: ti.f64):
        for i in range(vin.shape[0]):
            eout[i] = restitution(k, a, b, c, vin[i])

    run(v, out, kind, p0, p1, p2)
    return out.reshape(np.shape(speeds))
