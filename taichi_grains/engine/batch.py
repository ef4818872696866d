"""``BatchEngine``: B independent systems advanced by one fused Taichi kernel.

One time step of one system (docs/model.md; paper, Methods):

1. exact ballistic drift under gravity, x wrapped into [0, L_x);
2. a Verlet pair list (pairs closer than (1 + SKIN) d) built by sweep and prune along x
   (particles kept sorted by x, O(N) per build) and ordered bottom row first (rows of
   (1 + SKIN) d in the container frame, then x); rebuilt once the two largest displacements
   since the last build, relative to a common shift (the mean displacement, predicted from the
   last step), add up to SKIN d, so no contact can be missed;
3. ``n_sweeps`` Gauss-Seidel sweeps over the listed pairs in list order, each
   overlapping and approaching pair gets the binary impulse of
   docs/model.md#smooth-binary-collision,

       v_i' = v_i - (1/2) [(1 + e_n) u_n n + (1 - e_t) g_t],   v_j' = v_j + (same),

   with e_n = e(|u_n|) of the current u_n; then bottom and lid impacts with the velocity
   relative to the moving wall (§2.2), v' = v - (1 + e_n) u_n n - (1 - e_t) u_t;
4. checks, every ``CHECK_EVERY`` steps and before every recorded frame: NaN, a particle
   outside the container, a particle moving > 0.25 d per step.

Overlap correction. ``backoff``: colliding bodies go back along their pre-impact relative path
to the contact time tau and forward with the new velocities: r += (v' - v) tau for a pair (linear
relative motion under uniform gravity, docs/model.md#overlap-correction), a parabola with g and
the wall's acceleration for a wall, where e is taken at the impact speed. For e = 1 this is the
exact reflection, so no energy is created (a clamp would lift the particle against gravity).
``push``: no back-off. In both modes a residual overlap is removed by moving both partners
apart by half the overlap along n (centre of mass and potential energy unchanged) and by
clamping to walls; pair overlaps below 64 eps d^2 in r^2 (f64 round-off, e.g. right after a
back-off) are left alone.

Rest rule: impacts slower than ``v_rest`` get e = 0 (docs/model.md#rest-rule).

Rough spheres (``rough=True``, compiled in only then, so the smooth kernel is unchanged): each
sphere also spins about +y with omega, and impacts follow the three-parameter rule of
docs/model.md#rough-spheres. For a pair, t = (n_z, -n_x), the slip of the contact points is
s = (v_i - v_j) . t - a (omega_i + omega_j), and

    beta = min(beta0, -1 + mu (1 + e_n) (1 + 1/q) |u_n| / |s|),
    v_i -= (1/2) [(1 + e_n) u_n n + (q/(1+q)) (1 + beta) s t],   v_j += (same),
    omega_i += (1 + beta) s / (2 a (1 + q)),  omega_j += (same),

so s' = -beta s. At a wall (t_x = +1 bottom, -1 lid; s = t_x v_x - a omega) the same rule with
the wall's infinite mass, Delta v_t = -(q/(1+q)) (1 + beta) s, Delta omega = (1 + beta) s /
(a (1 + q)), where the Coulomb bound uses the normal velocity change the impact actually
applied (so a grain resting on the bottom feels mu g per unit time, as in the continuum).

Wall candidates. The wall sweep visits a list of the particles that can touch the bottom or the
lid, not all N. The list holds every particle within WALL_REACH = 2 SKIN d + WALL_SLACK d of
touching a wall when it is made. A particle not listed moves, until the next pair-list build,
by at most 2 SKIN d plus the change of the common shift: by the rebuild test, its deviation from
the common shift stays below SKIN d, at the list's making and now. So the list holds while the
common shift and the container have together moved less than WALL_SLACK d since it was made.
It is made again at every pair-list build and whenever that budget is spent; a particle that
the pair sweep moves (a back-off or a push, which no bound covers) is added if it is then near a
wall. Wall impacts of different particles are independent, so the result is that of the sweep
over all particles, bit for bit (tests/test_wall_candidates.py). The list is made outside the
drift: code added to the drift's loop changes how the compiler orders its sums (Taichi compiles
with fast math), and with them the rebuild decisions and the trajectories.

The systems loop is the only parallel loop; everything inside a system is serial (the sequential
resolution needs it, and 35 KB of state is L1/L2-resident), so the result is bitwise
reproducible for a given backend whatever the thread count. Many steps and frames run per launch
(launch overhead ~12 us would exceed a ~16 us step; docs/performance.md#traps-of-taichi-on-a-cpu).
Geometry sizes are compile-time constants (runtime integers in index arithmetic are slower).

Each step is written as its parts (``drift``, ``build_pairs``, ``pair_sweep``, ``wall_sweep``,
``mean_velocity``, ``check_all``), which ``BatchEngine.profile_part`` times one at a time
(``benchmarks/step_profile.py``, docs/performance.md#where-the-time-goes). Two of them are
written for the CPU's pipeline without changing a bit of the result: the drift keeps the two
largest deviations in four independent trackers (one chain of dependent max operations cost
~1.2 us of a ~7 us dry step), and the checks screen all particles branch-free before the
ordered pass that names the first failing one (1.9 -> 0.5 us per check); the wall sweep visits
the wall candidates only (above).
"""


import math

import numpy as np
import taichi as ti

from .laws import restitution

STATUS_OK = 0
STATUS_NAN = 1
STATUS_ESCAPED = 2
STATUS_TOO_FAST = 3
STATUS_PAIR_OVERFLOW = 4
STATUS_MESSAGES = {
    STATUS_NAN: "a particle position or velocity became NaN",
    STATUS_ESCAPED: "a particle left the container",
    STATUS_TOO_FAST: "a particle moved more than 0.25 d in one step (collisions could be missed)",
    STATUS_PAIR_OVERFLOW: "the neighbour-pair list overflowed its capacity",
}
# Verlet skin [diameters]: pairs closer than d (1 + SKIN) are listed; the list is rebuilt once
# the two largest displacements since the last build add up to SKIN d, so no contact is missed.
SKIN = 0.5
# Wall candidates (module docstring): how far [diameters] the common shift plus the container
# may move before the list is made again.
WALL_SLACK = 0.25
# Pair-list capacity per particle: non-overlapping disks have at most 9 neighbours within
# 1.5 d (4.5 pairs per particle), so only a broken-down, massively overlapping state overflows.
PAIRS_PER_PARTICLE = 8
TOO_FAST_FRACTION = 0.25
BIG = 1e300  # |value| below this, else NaN or infinite
# Steps between checks of the state (NaN, escape, speed); every recorded frame is checked too.
# A check every step cost ~6% of a wet step (measured); a particle faster than
# TOO_FAST_FRACTION d per step for fewer steps than this can go unreported.
CHECK_EVERY = 8
# The parts of a step that ``BatchEngine.profile_part`` times one at a time, in kernel order.
PROFILE_PARTS = ("drift", "build", "pair sweep", "walls", "mean velocity", "checks", "step")

# Per-system counters, accumulated over the whole run (index into the ``counters`` field).
COUNTER_NAMES = (
    "pair_collisions",        # binary impulses applied [-]
    "wall_collisions",        # wall impulses applied [-]
    "pair_virial",            # sum of d |J|/m over pair impulses [m^2/s]
    "pair_energy",            # kinetic energy change per mass from pair impulses [m^2/s^2]
    "wall_energy",            # kinetic energy change per mass from wall impulses [m^2/s^2]
    "correction_energy",      # potential energy per mass added by wall clamps [m^2/s^2]
    "max_overlap",            # largest pair overlap found before correction [m]
    "overlap_sum",            # sum of pair overlaps found [m]
    "overlap_count",          # number of overlapping pairs found [-]
    "max_wall_penetration",   # largest wall penetration found before correction [m]
    "list_rebuilds",          # neighbour-list builds [-]
)
_C = {name: k for k, name in enumerate(COUNTER_NAMES)}

# Per-system parameters (index into the ``params`` field, f64).
PARAM_NAMES = ("dt", "gravity", "omega", "amplitude", "e_t", "v_rest",
               "pair_p0", "pair_p1", "pair_p2", "wall_p0", "wall_p1", "wall_p2",
               "mu", "beta0", "wall_mu", "wall_beta0", "inertia_q")
_P = {name: k for k, name in enumerate(PARAM_NAMES)}
# Per-system integer parameters.
IPARAM_NAMES = ("n", "steps_per_frame", "pair_kind", "wall_kind", "n_sweeps", "backoff")
_I = {name: k for k, name in enumerate(IPARAM_NAMES)}


class BatchEngine:
    """Fields and the fused kernel for ``n_systems`` systems sharing one geometry.

    Geometry (diameter [m], width [m], height [m], periodic_z), the precision and ``rough``
    (spin and friction compiled in) are compile-time constants; everything else
    (N <= ``max_particles``, dt, driving, laws, e_t, friction, sweeps, correction mode) is per
    system, so one compiled kernel serves a whole sweep.
    """

    def __init__(self, n_systems: int, max_particles: int, *, diameter: float, width: float,
                 height: float, periodic_z: bool, precision: str, chunk_frames: int = 64,
                 record_dtype=np.float32, rough: bool = False):
        self.B = int(n_systems)
        self.NM = int(max_particles)
        self.K = int(chunk_frames)
        self.diameter = float(diameter)
        self.width = float(width)
        self.height = float(height)
        self.periodic_z = bool(periodic_z)
        self.rough = bool(rough)
        reach = diameter * (1.0 + SKIN)
        if width < 2 * reach or (periodic_z and height < 2 * reach):
            raise ValueError("each periodic direction must be at least 2 (1 + SKIN) d long")
        # Rows of height (1 + SKIN) d order the pair list bottom row first.
        self.n_rows = max(1, int(math.floor(height / reach)))
        self.PM = PAIRS_PER_PARTICLE * self.NM
        self.real = ti.f64 if precision == "f64" else ti.f32
        self.record_dtype = np.dtype(record_dtype)
        self.rec = ti.f32 if self.record_dtype == np.float32 else ti.f64
        self._fb = ti.FieldsBuilder()
        self._allocate()
        self._snode_tree = self._fb.finalize()
        self._build_kernels()

    # ------------------------------------------------------------------ fields
    def _allocate(self):
        B, NM, K = self.B, self.NM, self.K
        # Recorded frames, [position, velocity] x particle x (x, z): a NumPy array the kernel
        # writes into (no copy on the CPU backend, and its length is not compiled into the
        # kernel); a frame's positions are contiguous, so copying them out is a block copy.
        self._frames = np.zeros((B, K, 2, NM, 2), dtype=self.record_dtype)
        # Spin frames (B, K, NM); a 1-element stand-in for smooth engines, which never write it.
        self._spin_frames = np.zeros((B, K, NM) if self.rough else (1, 1, 1),
                                     dtype=self.record_dtype)
        fb = self._fb

        def field(dtype, shape):
            f = ti.field(dtype)
            fb.dense(ti.ij if len(shape) == 2 else ti.ijk, shape).place(f)
            return f

        def vector(dtype, n):
            f = ti.field(dtype)
            fb.dense(ti.i, n).place(f)
            return f

        self.x = field(self.real, (B, NM))
        self.z = field(self.real, (B, NM))
        self.vx = field(self.real, (B, NM))
        self.vz = field(self.real, (B, NM))
        # Angular velocity about +y [rad/s]; only rough engines allocate and use it.
        self.w = field(self.real, (B, NM)) if self.rough else None
        self.x0 = field(self.real, (B, NM))
        self.z0 = field(self.real, (B, NM))
        self.pair_p = field(ti.i32, (B, self.PM))
        self.pair_q = field(ti.i32, (B, self.PM))
        self.n_pairs = vector(ti.i32, B)
        # x order and x, z in that order, refreshed at each build; after the n sorted entries
        # come ghost copies of the first ones shifted by L_x (the scan then needs no wrap test).
        self.x_order = field(ti.i32, (B, 2 * NM + 1))
        self.xs = field(ti.f64, (B, 2 * NM + 1))
        self.zs = field(ti.f64, (B, 2 * NM + 1))
        # Counting sort of the pairs by row: counts, then cursors, of the first and the second
        # half of the candidate list (two independent chains of memory updates instead of one).
        self.row_cursor1 = field(ti.i32, (B, self.n_rows))
        self.row_cursor2 = field(ti.i32, (B, self.n_rows))
        self.row_of = field(ti.i32, (B, NM))  # row of each particle at the last build
        # Wall candidates: every particle that can touch the bottom or the lid before the list
        # is made again (list_walls), each once (wall_flag), so that the wall sweep visits these
        # instead of all N; n_wall < 0 means "make it on the next step". wall_ref: the predicted
        # common z shift [m] and the container bottom [m] when it was made.
        self.wall_list = field(ti.i32, (B, NM))
        self.wall_flag = field(ti.i32, (B, NM))
        self.n_wall = vector(ti.i32, B)
        self.wall_ref = field(ti.f64, (B, 2))
        # One slot more than the list: the branch-free compaction parks rejected candidates
        # (and any overflow) there. Rows are filled only for the kept pairs.
        self.scratch_p = field(ti.i32, (B, self.PM + 1))
        self.scratch_q = field(ti.i32, (B, self.PM + 1))
        self.scratch_row = field(ti.i32, (B, self.PM))
        # Mean displacement since the last build and mean velocity after the last step [m], [m/s].
        self.mean_shift = field(ti.f64, (B, 2))
        self.mean_v = field(ti.f64, (B, 2))
        self.params = field(ti.f64, (B, len(PARAM_NAMES)))
        self.iparams = field(ti.i32, (B, len(IPARAM_NAMES)))
        self.counters = field(ti.f64, (B, len(COUNTER_NAMES)))
        self.step_count = vector(ti.i64, B)
        self.status = vector(ti.i32, B)
        self.status_particle = vector(ti.i32, B)
        self.status_value = vector(ti.f64, B)
        self.frames_left = vector(ti.i32, B)
        self.frames_done = vector(ti.i32, B)

    # ------------------------------------------------------------------ kernels
    def _build_kernels(self):
        real, rec = self.real, self.rec
        x, z, vx, vz, w = self.x, self.z, self.vx, self.vz, self.w
        ROUGH = self.rough
        x_order, xs, zs = self.x_order, self.xs, self.zs
        row_cursor1, row_cursor2 = self.row_cursor1, self.row_cursor2
        row_of = self.row_of
        wall_list, wall_flag, n_wall = self.wall_list, self.wall_flag, self.n_wall
        wall_ref = self.wall_ref
        mean_shift, mean_v = self.mean_shift, self.mean_v
        scratch_p, scratch_q, scratch_row = self.scratch_p, self.scratch_q, self.scratch_row
        x0, z0, pair_p, pair_q, n_pairs = self.x0, self.z0, self.pair_p, self.pair_q, self.n_pairs
        PM = self.PM
        list_r2 = (self.diameter * (1.0 + SKIN)) ** 2
        skin_length = SKIN * self.diameter
        params, iparams, counters = self.params, self.iparams, self.counters
        step_count, status = self.step_count, self.status
        status_particle, status_value = self.status_particle, self.status_value
        frames_left, frames_done = self.frames_left, self.frames_done

        d = self.diameter
        d2 = d * d
        eps64 = float(np.finfo(np.float64).eps)
        push_tol = 64.0 * eps64 * d2  # [m^2], ~1e-14 d^2
        r = 0.5 * d
        Lx = self.width
        Lz = self.height
        NR = self.n_rows
        row_h = Lz / NR
        reach = d * (1.0 + SKIN)
        PZ = self.periodic_z
        B = self.B
        fast2 = (TOO_FAST_FRACTION * d) ** 2
        # Slack for the "left the container" check; walls clamp every particle back each step.
        escape_slack = 0.5 * d
        # Wall candidates (docstring): listed within WALL_REACH of touching a wall; the list
        # holds while the common shift and the container have moved less than WALL_SLACK d
        # since it was made (WALL_TINY covers the round-off of the tests, f32 storage included).
        WALL_TINY = 1e-4 * d
        WALL_REACH = 2.0 * skin_length + WALL_SLACK * d
        wall_hold = WALL_SLACK * d - WALL_TINY
        P, IP, C = _P, _I, _C

        @ti.func
        def bump(b, k, v):
            # Plain read-modify-write: `field[...] += v` inside the parallel systems loop would
            # compile to an atomic (lock-prefixed) update, several times slower.
            counters[b, k] = counters[b, k] + v

        @ti.func
        def wrap(v, period):
            # Back into [0, period); a step moves far less than one period.
            if v >= period:
                v -= period
            elif v < 0.0:
                v += period
            return v

        @ti.func
        def min_image(dv, period):
            if dv > 0.5 * period:
                dv -= period
            elif dv < -0.5 * period:
                dv += period
            return dv

        @ti.func
        def wrap_x(xv):
            return wrap(xv, Lx)

        @ti.func
        def wrap_z(zv):
            return wrap(zv, Lz)

        @ti.func
        def min_image_x(dx):
            return min_image(dx, Lx)

        @ti.func
        def min_image_z(dz):
            if ti.static(PZ):
                dz = min_image(dz, Lz)
            return dz

        @ti.func
        def container_z(b, t):
            return params[b, P["amplitude"]] * ti.sin(params[b, P["omega"]] * t)

        @ti.func
        def container_v(b, t):
            w = params[b, P["omega"]]
            return params[b, P["amplitude"]] * w * ti.cos(w * t)

        @ti.func
        def near_wall(zr, zw, reach_z):
            # 1 if a particle at height zr [m] is within reach_z [m] of touching the bottom
            # (container bottom zw) or the lid.
            return ti.select((zr < zw + r + reach_z) | (zr > zw + Lz - r - reach_z), 1, 0)

        @ti.func
        def list_walls(b, n, zw, s_z):
            # The wall candidates (docstring, "Wall candidates") for the container bottom zw and
            # the predicted common z shift s_z [m] of this step.
            m = 0
            for i in range(n):
                near = near_wall(ti.cast(z[b, i], ti.f64), zw, WALL_REACH)
                wall_flag[b, i] = near
                wall_list[b, m] = i  # branch-free compaction: kept if near
                m += near
            n_wall[b] = m
            wall_ref[b, 0] = s_z
            wall_ref[b, 1] = zw

        @ti.func
        def note_wall(b, i, zw):
            # The pair sweep moved particle i (a back-off or a push), which no bound covers:
            # list it if it is now near a wall and not listed yet.
            if ti.static(not PZ):
                if wall_flag[b, i] == 0 and near_wall(ti.cast(z[b, i], ti.f64), zw,
                                                      WALL_TINY) != 0:
                    wall_flag[b, i] = 1
                    wall_list[b, n_wall[b]] = i
                    n_wall[b] = n_wall[b] + 1

        @ti.func
        def pair_row(b, k):
            # Row of candidate pair k: that of its lower partner (kept in scratch_row).
            p = scratch_p[b, k]
            q = scratch_q[b, k]
            dz = min_image_z(z[b, q] - z[b, p])
            r = ti.select(dz < 0.0, row_of[b, q], row_of[b, p])
            scratch_row[b, k] = r
            return r

        @ti.func
        def build_pairs(b, n, zw):
            # Sweep and prune along x: keep the particles sorted by x (insertion sort, O(N) on
            # the nearly sorted order of the last build; ties keep their order), then each
            # particle meets only those within (1 + SKIN) d ahead of it, wrapping at x = L_x.
            # The sort and the scan read contiguous sorted copies (xs, zs) of the coordinates:
            # indirect loads x[x_order[k]] in the inner loops cost more than the comparisons.
            if n_pairs[b] < 0:
                for i in range(n):
                    x_order[b, i] = i
            for a in range(n):
                xs[b, a] = x[b, x_order[b, a]]
            for a in range(1, n):
                key = x_order[b, a]
                xk = xs[b, a]
                j = a - 1
                while j >= 0 and xs[b, j] > xk:
                    x_order[b, j + 1] = x_order[b, j]
                    xs[b, j + 1] = xs[b, j]
                    j -= 1
                x_order[b, j + 1] = key
                xs[b, j + 1] = xk
            for a in range(n):
                zs[b, a] = z[b, x_order[b, a]]
            mean_shift[b, 0] = 0.0
            mean_shift[b, 1] = 0.0
            for i in range(n):
                x0[b, i] = x[b, i]
                z0[b, i] = z[b, i]
                # Row of each particle; a pair goes into the row of its lower partner, so the
                # list is ordered bottom row first (zw = 0 for a periodic z).
                row = ti.cast(ti.floor((ti.cast(z[b, i], ti.f64) - zw) / row_h), ti.i32)
                row_of[b, i] = ti.min(ti.max(row, 0), NR - 1)
            # Ghosts: entries n + g repeat the first particles at x + L_x, up to and including
            # the first one at x >= reach (or a stop value), so every scan below ends before it.
            g = 0
            while g < n:
                xs[b, n + g] = xs[b, g] + Lx
                zs[b, n + g] = zs[b, g]
                x_order[b, n + g] = x_order[b, g]
                if xs[b, g] >= reach:
                    break
                g += 1
            if g == n:
                xs[b, 2 * n] = 2.0 * Lx + reach
            # L_x >= 2 reach, so no particle meets its own ghost or a pair twice.
            m = 0
            for a in range(n):
                xp = xs[b, a]
                zp = zs[b, a]
                p = x_order[b, a]
                k = a + 1
                while True:
                    dx = xs[b, k] - xp
                    if dx >= reach:
                        break
                    dz = min_image_z(zs[b, k] - zp)
                    # Branch-free compaction: many candidates are hits, so a branch on the
                    # distance would mispredict often. Each candidate is written to the next
                    # free slot (the spare last slot, PM, takes any overflow), kept if a hit.
                    slot = ti.min(m, PM)
                    scratch_p[b, slot] = p
                    scratch_q[b, slot] = x_order[b, k]
                    m += ti.select(dx * dx + dz * dz < list_r2, 1, 0)
                    k += 1
            if m > PM:
                status[b] = STATUS_PAIR_OVERFLOW
                status_value[b] = m
                m = PM
            # Stable counting sort of the pairs by row (x order within a row). The list is cut
            # in two halves, [0, h) and [h, m), counted and placed side by side: in a row, the
            # second half's pairs go after the first half's.
            h = m // 2
            for r in range(NR):
                row_cursor1[b, r] = 0
                row_cursor2[b, r] = 0
            for k in range(h):
                r1 = pair_row(b, k)
                r2 = pair_row(b, h + k)
                row_cursor1[b, r1] = row_cursor1[b, r1] + 1
                row_cursor2[b, r2] = row_cursor2[b, r2] + 1
            if m > 2 * h:
                r2 = pair_row(b, m - 1)
                row_cursor2[b, r2] = row_cursor2[b, r2] + 1
            begin = 0
            for r in range(NR):
                n1 = row_cursor1[b, r]
                n2 = row_cursor2[b, r]
                row_cursor1[b, r] = begin
                row_cursor2[b, r] = begin + n1
                begin += n1 + n2
            for k in range(h):
                r1 = scratch_row[b, k]
                r2 = scratch_row[b, h + k]
                s1 = row_cursor1[b, r1]
                s2 = row_cursor2[b, r2]
                pair_p[b, s1] = scratch_p[b, k]
                pair_q[b, s1] = scratch_q[b, k]
                pair_p[b, s2] = scratch_p[b, h + k]
                pair_q[b, s2] = scratch_q[b, h + k]
                row_cursor1[b, r1] = s1 + 1
                row_cursor2[b, r2] = s2 + 1
            if m > 2 * h:
                r2 = scratch_row[b, m - 1]
                s2 = row_cursor2[b, r2]
                pair_p[b, s2] = scratch_p[b, m - 1]
                pair_q[b, s2] = scratch_q[b, m - 1]
            n_pairs[b] = m
            bump(b, C["list_rebuilds"], 1.0)

        @ti.func
        def sweep_pairs(b, dt, zw, e_t, v_rest, kind, a0, a1, a2, backoff, mu, beta0, q_ratio,
                        q_mass, spin_pair):
            # The sweep's counters stay in registers and go to the counter field once at the
            # end: read-modify-writes of the field per pair cost ~6% of a wet step (measured).
            max_ov = 0.0
            ov_sum = 0.0
            ov_count = 0.0
            n_coll = 0.0
            virial = 0.0
            energy = 0.0
            dt_margin = dt * (1.0 + 16.0 * eps64)
            for k in range(n_pairs[b]):
                p = pair_p[b, k]
                q = pair_q[b, k]
                dx = min_image_x(ti.cast(x[b, p] - x[b, q], ti.f64))
                dz = min_image_z(ti.cast(z[b, p] - z[b, q], ti.f64))
                r2 = dx * dx + dz * dz
                if r2 < d2:
                    dist = ti.sqrt(r2)
                    ov = d - dist
                    max_ov = ti.max(max_ov, ov)
                    ov_sum += ov
                    ov_count += 1.0
                    nx_ = 0.0
                    nz_ = 1.0
                    if dist > 0.0:
                        inv = 1.0 / dist
                        nx_ = dx * inv
                        nz_ = dz * inv
                    gx = ti.cast(vx[b, p] - vx[b, q], ti.f64)
                    gz = ti.cast(vz[b, p] - vz[b, q], ti.f64)
                    # Approaching iff g . dr < 0: the sign needs no square root, so the branch
                    # resolves early (and a pair at dr = 0 is only pushed apart, below).
                    gdr = gx * dx + gz * dz
                    if gdr < 0.0:
                        un = ti.min(gx * nx_ + gz * nz_, 0.0)
                        vn = -un
                        e = restitution(kind, a0, a1, a2, vn)
                        if vn < v_rest:
                            e = 0.0
                        jx = 0.0
                        jz = 0.0
                        if ti.static(ROUGH):
                            # Contact-point slip along t = (n_z, -n_x), spin included; the
                            # tangential part of the impulse is (1 + beta) s (docstring).
                            tx_ = nz_
                            tz_ = -nx_
                            slip = gx * tx_ + gz * tz_ - r * (w[b, p] + w[b, q])
                            beta = beta0
                            bound = mu * (1.0 + e) * q_ratio * vn
                            if bound < (1.0 + beta0) * ti.abs(slip):  # slides: Coulomb
                                beta = -1.0 + bound / ti.abs(slip)
                            bs = (1.0 + beta) * slip
                            # Written so that mu = 0 (bs = 0) gives the smooth kernel's
                            # numbers bit for bit.
                            jx = 0.5 * ((1.0 + e) * un * nx_ + q_mass * bs * tx_)
                            jz = 0.5 * ((1.0 + e) * un * nz_ + q_mass * bs * tz_)
                            dw = bs * spin_pair
                            w[b, p] = ti.cast(w[b, p] + dw, real)
                            w[b, q] = ti.cast(w[b, q] + dw, real)
                            energy -= 0.25 * ((1.0 - e * e) * un * un
                                              + q_mass * (1.0 - beta * beta) * slip * slip)
                        else:
                            gtx = gx - un * nx_
                            gtz = gz - un * nz_
                            # Equal masses: mu/m = 1/2 (docs/model.md#smooth-binary-collision).
                            jx = 0.5 * ((1.0 + e) * un * nx_ + (1.0 - e_t) * gtx)
                            jz = 0.5 * ((1.0 + e) * un * nz_ + (1.0 - e_t) * gtz)
                            energy -= 0.25 * ((1.0 - e * e) * un * un
                                              + (1.0 - e_t * e_t) * (gtx * gtx + gtz * gtz))
                        vx[b, p] = ti.cast(vx[b, p] - jx, real)
                        vz[b, p] = ti.cast(vz[b, p] - jz, real)
                        vx[b, q] = ti.cast(vx[b, q] + jx, real)
                        vz[b, q] = ti.cast(vz[b, q] + jz, real)
                        n_coll += 1.0
                        virial += d * 0.5 * (1.0 + e) * vn
                        if backoff != 0:
                            # Time since contact along the pre-impact relative path:
                            # |dr - g tau| = d, with c = |dr|^2 - d^2 < 0
                            # (docs/model.md#overlap-correction).
                            a = gx * gx + gz * gz
                            num = gdr + ti.sqrt(ti.max(gdr * gdr - a * (r2 - d2), 0.0))
                            # tau = min(max(num / a, 0), dt). In dense clusters most overlaps
                            # are older than a step (tau = dt): the division, on the chain to
                            # the next impact, is skipped where num / a rounds to >= dt for
                            # sure (a margin of 16 eps over round-off), so the result is the
                            # same bit for bit.
                            tau = dt
                            if num < a * dt_margin:
                                tau = ti.min(ti.max(num / a, 0.0), dt)
                            x[b, p] = ti.cast(wrap_x(x[b, p] - jx * tau), real)
                            z[b, p] = ti.cast(z[b, p] - jz * tau, real)
                            x[b, q] = ti.cast(wrap_x(x[b, q] + jx * tau), real)
                            z[b, q] = ti.cast(z[b, q] + jz * tau, real)
                            note_wall(b, p, zw)
                            note_wall(b, q, zw)
                            dx -= 2.0 * jx * tau
                            dz -= 2.0 * jz * tau
                            r2 = dx * dx + dz * dz
                    # After a back-off the pair is at contact up to round-off; a push of that
                    # size is noise, and testing for it exactly would be a coin flip for the
                    # branch predictor.
                    if r2 < d2 - push_tol:
                        dist = ti.sqrt(r2)
                        if dist > 0.0:
                            nx_ = dx / dist
                            nz_ = dz / dist
                        s = 0.5 * (d - dist)
                        x[b, p] = ti.cast(wrap_x(x[b, p] + s * nx_), real)
                        z[b, p] = ti.cast(z[b, p] + s * nz_, real)
                        x[b, q] = ti.cast(wrap_x(x[b, q] - s * nx_), real)
                        z[b, q] = ti.cast(z[b, q] - s * nz_, real)
                        if ti.static(PZ):
                            z[b, p] = ti.cast(wrap_z(z[b, p]), real)
                            z[b, q] = ti.cast(wrap_z(z[b, q]), real)
                        note_wall(b, p, zw)
                        note_wall(b, q, zw)
            counters[b, C["max_overlap"]] = ti.max(counters[b, C["max_overlap"]], max_ov)
            bump(b, C["overlap_sum"], ov_sum)
            bump(b, C["overlap_count"], ov_count)
            bump(b, C["pair_collisions"], n_coll)
            bump(b, C["pair_virial"], virial)
            bump(b, C["pair_energy"], energy)

        @ti.func
        def wall_impact(b, i, zw, vw, omega, dt, e_t, v_rest, g, kind, a0, a1, a2, backoff,
                        mu, beta0, q_ratio, q_mass, spin_wall):
            # Bottom or lid impact of particle i, relative to the moving wall
            # (docs/model.md#wall-impact).
            z_bottom = zw + r
            z_lid = zw + Lz - r
            zi = ti.cast(z[b, i], ti.f64)
            vzi = ti.cast(vz[b, i], ti.f64)
            vxi = ti.cast(vx[b, i], ti.f64)
            pen = z_bottom - zi
            sign = 1.0  # wall normal, into the domain
            z_wall = z_bottom
            if zi - z_lid > pen:
                pen = zi - z_lid
                sign = -1.0
                z_wall = z_lid
            if pen > 0.0:
                counters[b, C["max_wall_penetration"]] = ti.max(
                    counters[b, C["max_wall_penetration"]], pen)
                un = sign * (vzi - vw)
                if un < 0.0:
                    u_c = un  # normal velocity relative to the wall at the impact
                    tau = 0.0
                    # Relative normal acceleration of particle and wall, -g - z_w'' with
                    # z_w'' = -omega^2 z_w: under gravity and a vibrating wall the relative
                    # motion within the step is a parabola, not a line.
                    acc = sign * (-g + omega * omega * zw)
                    if backoff != 0:
                        # Time since contact: gap(t - tau) = 0 for the gap -pen now, i.e.
                        # acc tau^2 / 2 - un tau - pen = 0 (stable root form).
                        disc = un * un + 2.0 * acc * pen
                        tau = pen / -un
                        if disc >= 0.0:
                            tau = 2.0 * pen / (-un + ti.sqrt(disc))
                        tau = ti.min(tau, dt)
                        u_c = ti.min(un - acc * tau, 0.0)
                    vn = -u_c
                    e = restitution(kind, a0, a1, a2, vn)
                    if vn < v_rest:
                        e = 0.0
                    vx_new = vxi
                    if ti.static(not ROUGH):
                        vx_new = e_t * vxi
                    vz_new = vzi - (1.0 + e) * un * sign
                    if backoff != 0:
                        # Replay the last tau with the rebound velocity: exact for a
                        # parabolic relative path, so e = 1 creates no energy.
                        u_end = -e * u_c + acc * tau
                        gap = -e * u_c * tau + 0.5 * acc * tau * tau
                        if gap < 0.0:  # lands again within the step: rests on the wall
                            gap = 0.0
                            u_end = ti.max(u_end, 0.0)
                        vz_new = vw + sign * u_end
                        zi = z_wall + sign * gap
                    spin_energy = 0.0
                    if ti.static(ROUGH):
                        # t_x = sign (t = (1, 0) at the bottom, (-1, 0) at the lid); the
                        # Coulomb bound on the normal velocity change actually applied.
                        wi = ti.cast(w[b, i], ti.f64)
                        slip = sign * vxi - r * wi
                        beta = beta0
                        bound = mu * q_ratio * sign * (vz_new - vzi)
                        if bound < (1.0 + beta0) * ti.abs(slip):
                            beta = -1.0 + bound / ti.abs(slip)
                        bs = (1.0 + beta) * slip
                        vx_new = vxi - q_mass * bs * sign
                        w_new = wi + bs * spin_wall
                        w[b, i] = ti.cast(w_new, real)
                        spin_energy = 0.5 * params[b, P["inertia_q"]] * r * r * (
                            w_new * w_new - wi * wi)
                    if backoff != 0:
                        x[b, i] = ti.cast(wrap_x(x[b, i] + (vx_new - vxi) * tau), real)
                    bump(b, C["wall_collisions"], 1.0)
                    bump(b, C["wall_energy"], 0.5 * (
                        vx_new * vx_new + vz_new * vz_new - vxi * vxi - vzi * vzi)
                        + spin_energy)
                    vz[b, i] = ti.cast(vz_new, real)
                    vx[b, i] = ti.cast(vx_new, real)
                if sign * (zi - z_wall) < 0.0:
                    bump(b, C["correction_energy"], g * (z_wall - zi))
                    zi = z_wall
                z[b, i] = ti.cast(zi, real)

        @ti.func
        def check_particle(b, i, zw, dt):
            xi = ti.cast(x[b, i], ti.f64)
            zi = ti.cast(z[b, i], ti.f64)
            vxi = ti.cast(vx[b, i], ti.f64)
            vzi = ti.cast(vz[b, i], ti.f64)
            code = STATUS_OK
            value = 0.0
            outside = False
            if ti.static(not PZ):
                outside = zi - zw < -escape_slack or zi - zw > Lz + escape_slack
            # A NaN fails every comparison. (Not "v == v": Taichi folds that to true.)
            finite = (ti.abs(xi) < BIG) & (ti.abs(zi) < BIG) & (ti.abs(vxi) < BIG) & (
                ti.abs(vzi) < BIG)
            if ti.static(ROUGH):
                finite = finite & (ti.abs(ti.cast(w[b, i], ti.f64)) < BIG)
            if not finite:
                code = STATUS_NAN
            elif outside:
                code = STATUS_ESCAPED
                value = zi - zw
            elif (vxi * vxi + vzi * vzi) * dt * dt > fast2:
                code = STATUS_TOO_FAST
                value = ti.sqrt(vxi * vxi + vzi * vzi)
            if code != STATUS_OK and status[b] == STATUS_OK:
                status[b] = code
                status_particle[b] = i
                status_value[b] = value

        @ti.func
        def mean_velocity(b, n):
            # Predicts the next step's mean displacement (the rebuild test's common shift).
            svx = 0.0
            svz = 0.0
            for i in range(n):
                svx += vx[b, i]
                svz += vz[b, i]
            mean_v[b, 0] = svx / n
            mean_v[b, 1] = svz / n

        @ti.func
        def wall_now(b):
            # Container bottom [m] at the time of the last completed step (0 if z is periodic).
            zw = 0.0
            if ti.static(not PZ):
                zw = container_z(b, ti.cast(step_count[b], ti.f64) * params[b, P["dt"]])
            return zw

        @ti.func
        def check_all(b):
            # Every check on every particle: every CHECK_EVERY steps and before each frame.
            # A branch-free pass finds whether any particle fails (the same conditions as
            # check_particle); only then does the ordered pass name the first one.
            zw = wall_now(b)
            dt = params[b, P["dt"]]
            n = iparams[b, IP["n"]]
            bad = 0
            for i in range(n):
                xi = ti.cast(x[b, i], ti.f64)
                zi = ti.cast(z[b, i], ti.f64)
                vxi = ti.cast(vx[b, i], ti.f64)
                vzi = ti.cast(vz[b, i], ti.f64)
                ok = (ti.abs(xi) < BIG) & (ti.abs(zi) < BIG) & (ti.abs(vxi) < BIG) & (
                    ti.abs(vzi) < BIG) & ((vxi * vxi + vzi * vzi) * dt * dt <= fast2)
                if ti.static(ROUGH):
                    ok = ok & (ti.abs(ti.cast(w[b, i], ti.f64)) < BIG)
                if ti.static(not PZ):
                    ok = ok & (zi - zw >= -escape_slack) & (zi - zw <= Lz + escape_slack)
                bad = bad | ti.select(ok, 0, 1)
            if bad != 0:
                for i in range(n):
                    check_particle(b, i, zw, dt)

        @ti.func
        def spin_factors(b):
            # Rough spheres (docstring): (1 + 1/q) for the Coulomb bound of a pair and a wall,
            # q/(1+q) for the tangential impulse, and the spin change per unit (1 + beta) s.
            q = params[b, P["inertia_q"]]
            return 1.0 + 1.0 / q, q / (1.0 + q), 1.0 / (2.0 * r * (1.0 + q))

        @ti.func
        def drift_one(b, i, dt, drop, g, sx, sz):
            xi = wrap_x(x[b, i] + vx[b, i] * dt)
            zi = z[b, i] + vz[b, i] * dt - drop
            if ti.static(PZ):
                zi = wrap_z(zi)
            x[b, i] = ti.cast(xi, real)
            z[b, i] = ti.cast(zi, real)
            vz[b, i] = ti.cast(vz[b, i] - g * dt, real)
            dxi = min_image_x(xi - x0[b, i])
            dzi = min_image_z(zi - z0[b, i])
            mx = dxi - sx
            mz = dzi - sz
            return dxi, dzi, mx * mx + mz * mz

        @ti.func
        def drift(b, n, dt, g):
            # Step 1: exact ballistic drift of every particle; returns 1 if the pair list must
            # be rebuilt.
            # A common shift s of all particles changes no pair distance, so the distance of a
            # pair can have shrunk by at most |dr_i - s| + |dr_j - s| since the last build, for
            # any s: rebuild once the two largest such deviations add up to the skin. s is the
            # mean displacement since the build, predicted from the last step's mean and mean
            # velocity (one pass instead of two), so the layer's collective flight and impacts
            # cost no rebuilds.
            drop = 0.5 * g * dt * dt
            sx = mean_shift[b, 0] + mean_v[b, 0] * dt
            sz = mean_shift[b, 1] + mean_v[b, 1] * dt - drop
            tx = 0.0
            tz = 0.0
            # The two largest deviations, kept by four trackers (particles i mod 4) and merged:
            # four short dependency chains instead of one long one; the same two values.
            f0 = 0.0
            s0 = 0.0
            f1 = 0.0
            s1 = 0.0
            f2 = 0.0
            s2 = 0.0
            f3 = 0.0
            s3 = 0.0
            for h in range(n // 4):
                i = 4 * h
                dx0, dz0, m0 = drift_one(b, i, dt, drop, g, sx, sz)
                dx1, dz1, m1 = drift_one(b, i + 1, dt, drop, g, sx, sz)
                dx2, dz2, m2 = drift_one(b, i + 2, dt, drop, g, sx, sz)
                dx3, dz3, m3 = drift_one(b, i + 3, dt, drop, g, sx, sz)
                tx += dx0
                tz += dz0
                tx += dx1
                tz += dz1
                tx += dx2
                tz += dz2
                tx += dx3
                tz += dz3
                s0 = ti.max(s0, ti.min(f0, m0))
                f0 = ti.max(f0, m0)
                s1 = ti.max(s1, ti.min(f1, m1))
                f1 = ti.max(f1, m1)
                s2 = ti.max(s2, ti.min(f2, m2))
                f2 = ti.max(f2, m2)
                s3 = ti.max(s3, ti.min(f3, m3))
                f3 = ti.max(f3, m3)
            for i in range(4 * (n // 4), n):
                dxi, dzi, mi = drift_one(b, i, dt, drop, g, sx, sz)
                tx += dxi
                tz += dzi
                s0 = ti.max(s0, ti.min(f0, mi))
                f0 = ti.max(f0, mi)
            # Merge: the largest of the four maxima, and the largest of everything else.
            fa = ti.max(f0, f1)
            fb = ti.max(f2, f3)
            first2 = ti.max(fa, fb)
            second2 = ti.max(ti.max(ti.max(s0, s1), ti.max(s2, s3)),
                             ti.max(ti.min(f0, f1), ti.min(f2, f3)))
            second2 = ti.max(second2, ti.min(fa, fb))
            mean_shift[b, 0] = tx / n
            mean_shift[b, 1] = tz / n
            return ti.select(ti.sqrt(first2) + ti.sqrt(second2) > skin_length, 1, 0)

        @ti.func
        def pair_sweep(b, dt, zw):
            # One Gauss-Seidel sweep over the listed pairs (step 3).
            q_ratio, q_mass, spin_pair = spin_factors(b)
            sweep_pairs(b, dt, zw, params[b, P["e_t"]], params[b, P["v_rest"]],
                        iparams[b, IP["pair_kind"]], params[b, P["pair_p0"]],
                        params[b, P["pair_p1"]], params[b, P["pair_p2"]],
                        iparams[b, IP["backoff"]], params[b, P["mu"]], params[b, P["beta0"]],
                        q_ratio, q_mass, spin_pair)

        @ti.func
        def wall_sweep(b, dt, zw, vw):
            # Bottom and lid impacts (step 3) of the wall candidates: a particle not listed
            # cannot touch a wall, and the wall impacts of different particles are independent,
            # so this is the sweep over every particle, but for the order of the counter sums.
            q_ratio, q_mass, spin_pair = spin_factors(b)
            for k in range(n_wall[b]):
                i = wall_list[b, k]
                wall_impact(b, i, zw, vw, params[b, P["omega"]], dt, params[b, P["e_t"]],
                            params[b, P["v_rest"]], params[b, P["gravity"]],
                            iparams[b, IP["wall_kind"]], params[b, P["wall_p0"]],
                            params[b, P["wall_p1"]], params[b, P["wall_p2"]],
                            iparams[b, IP["backoff"]], params[b, P["wall_mu"]],
                            params[b, P["wall_beta0"]], q_ratio, q_mass, 2.0 * spin_pair)

        @ti.func
        def step(b):
            n = iparams[b, IP["n"]]
            dt = params[b, P["dt"]]
            g = params[b, P["gravity"]]
            # The drift's predicted common z shift (the same expression as in drift).
            s_z = mean_shift[b, 1] + mean_v[b, 1] * dt - 0.5 * g * dt * dt
            rebuild = drift(b, n, dt, g)
            step_count[b] = step_count[b] + 1
            t = ti.cast(step_count[b], ti.f64) * dt
            zw = 0.0
            vw = 0.0
            if ti.static(not PZ):
                zw = container_z(b, t)
                vw = container_v(b, t)
            if rebuild != 0 or n_pairs[b] < 0:
                build_pairs(b, n, zw)
                s_z = 0.0  # z0 = z now: the deviations start from zero
            if ti.static(not PZ):
                if (rebuild != 0 or n_wall[b] < 0
                        or ti.abs(s_z - wall_ref[b, 0]) + ti.abs(zw - wall_ref[b, 1])
                        >= wall_hold):
                    list_walls(b, n, zw, s_z)
            for _ in range(iparams[b, IP["n_sweeps"]]):
                pair_sweep(b, dt, zw)
                if ti.static(not PZ):
                    wall_sweep(b, dt, zw, vw)
            mean_velocity(b, n)
            if step_count[b] % CHECK_EVERY == 0:
                check_all(b)

        @ti.func
        def record(b, k, out: ti.template(), spin_out: ti.template()):
            for i in range(iparams[b, IP["n"]]):
                out[b, k, 0, i, 0] = ti.cast(x[b, i], rec)
                out[b, k, 0, i, 1] = ti.cast(z[b, i], rec)
                out[b, k, 1, i, 0] = ti.cast(vx[b, i], rec)
                out[b, k, 1, i, 1] = ti.cast(vz[b, i], rec)
                if ti.static(ROUGH):
                    spin_out[b, k, i] = ti.cast(w[b, i], rec)

        @ti.kernel
        def advance(n_frames: ti.i32, out: ti.types.ndarray(dtype=rec, ndim=5),
                    spin_out: ti.types.ndarray(dtype=rec, ndim=3)):
            # One thread per system, dynamically scheduled (block_dim=1): systems differ in cost.
            ti.loop_config(block_dim=1)
            for b in range(B):
                done = 0
                todo = ti.min(n_frames, frames_left[b])
                for k in range(todo):
                    if status[b] == STATUS_OK:
                        for _ in range(iparams[b, IP["steps_per_frame"]]):
                            if status[b] == STATUS_OK:
                                step(b)
                        if status[b] == STATUS_OK:
                            check_all(b)
                        if status[b] == STATUS_OK:
                            record(b, k, out, spin_out)
                            done += 1
                frames_done[b] = done
                frames_left[b] = frames_left[b] - done

        @ti.kernel
        def rebuild_lists():
            for b in range(B):
                build_pairs(b, iparams[b, IP["n"]], wall_now(b))
                n_wall[b] = -1  # the wall list's bound starts from a build: make it anew

        @ti.kernel
        def profile_part(part: ti.i32, reps: ti.i32):
            # One part of a step (PROFILE_PARTS), `reps` times on system 0's current state;
            # compiled on the first call only (benchmarks/step_profile.py).
            for b in range(1):
                n = iparams[b, IP["n"]]
                dt = params[b, P["dt"]]
                if ti.static(not PZ):
                    # The pair sweep adds to the wall candidates, and the walls visit them.
                    if n_wall[b] < 0:
                        list_walls(b, n, wall_now(b), 0.0)
                for _ in range(reps):
                    if part == 0:
                        # Kept, so that the rebuild test is not optimised away.
                        needed = drift(b, n, dt, params[b, P["gravity"]])
                        frames_done[b] = frames_done[b] + needed
                    elif part == 1:
                        build_pairs(b, n, wall_now(b))
                    elif part == 2:
                        pair_sweep(b, dt, wall_now(b))
                    elif part == 3:
                        if ti.static(not PZ):
                            t = ti.cast(step_count[b], ti.f64) * dt
                            wall_sweep(b, dt, container_z(b, t), container_v(b, t))
                    elif part == 4:
                        mean_velocity(b, n)
                    elif part == 5:
                        check_all(b)
                    else:
                        step(b)

        self._advance = advance
        self._profile_part = profile_part
        self._rebuild_lists = rebuild_lists

    # ------------------------------------------------------------------ host API
    def load(self, systems: list[dict]):
        """Set per-system state and parameters from dictionaries (see ``simulate``)."""
        B, NM = self.B, self.NM
        pos = np.zeros((B, NM, 2))
        vel = np.zeros((B, NM, 2))
        spin = np.zeros((B, NM))
        # Slots beyond a system's n stay zero; no loop visits them.
        params = np.zeros((B, len(PARAM_NAMES)))
        iparams = np.zeros((B, len(IPARAM_NAMES)), dtype=np.int32)
        frames = np.zeros(B, dtype=np.int32)
        for b, s in enumerate(systems):
            n = s["n"]
            pos[b, :n] = s["position"]
            vel[b, :n] = s["velocity"]
            if s.get("angular_velocity") is not None:
                if not self.rough:
                    raise ValueError("a smooth engine (rough=False) cannot take spins")
                spin[b, :n] = s["angular_velocity"]
            for name in PARAM_NAMES:
                params[b, _P[name]] = s[name]
            for name in IPARAM_NAMES:
                iparams[b, _I[name]] = s[name]
            frames[b] = s["frames"]
        np_real = np.float64 if self.real == ti.f64 else np.float32
        self.x.from_numpy(pos[:, :, 0].astype(np_real))
        self.z.from_numpy(pos[:, :, 1].astype(np_real))
        self.vx.from_numpy(vel[:, :, 0].astype(np_real))
        self.vz.from_numpy(vel[:, :, 1].astype(np_real))
        if self.rough:
            self.w.from_numpy(spin.astype(np_real))
        self.params.from_numpy(params)
        self.iparams.from_numpy(iparams)
        self.counters.fill(0.0)
        self.step_count.from_numpy(np.array([s.get("start_step", 0) for s in systems]
                                             + [0] * (B - len(systems)), dtype=np.int64))
        self.status.fill(STATUS_OK)
        self.status_particle.fill(-1)
        self.status_value.fill(0.0)
        self.frames_left.from_numpy(frames)
        self.frames_done.fill(0)
        self.n_pairs.fill(-1)  # forces a neighbour-list build on the first step
        self.n_wall.fill(-1)  # and a wall-candidate list
        self.mean_shift.fill(0.0)
        self.mean_v.fill(0.0)
        self._restore([s.get("checkpoint") for s in systems])

    # The bookkeeping besides positions and velocities that the next step depends on: the step
    # count (time, drive phase), the Verlet list and its reference positions, the x order of
    # the last build and the predicted common shift. Restoring it continues a run bit for bit.
    _CHECKPOINT = ("step", "x0", "z0", "x_order", "pair_p", "pair_q", "mean_shift", "mean_v")

    def checkpoint(self) -> list[dict]:
        """Per system, the bookkeeping that continues a run exactly (plain lists, JSON-ready);
        pass it back as ``system["checkpoint"]`` to ``load`` with the state of ``state()``."""
        n = self.iparams.to_numpy()[:, _I["n"]]
        m = self.n_pairs.to_numpy()
        step = self.step_count.to_numpy()
        x0, z0, order = self.x0.to_numpy(), self.z0.to_numpy(), self.x_order.to_numpy()
        pp, pq = self.pair_p.to_numpy(), self.pair_q.to_numpy()
        shift, mv = self.mean_shift.to_numpy(), self.mean_v.to_numpy()
        out = []
        for b in range(self.B):
            k = max(int(m[b]), 0)
            out.append({"step": int(step[b]), "x0": x0[b, :n[b]].astype(float).tolist(),
                        "z0": z0[b, :n[b]].astype(float).tolist(),
                        "x_order": order[b, :n[b]].tolist(), "pair_p": pp[b, :k].tolist(),
                        "pair_q": pq[b, :k].tolist(), "mean_shift": shift[b].tolist(),
                        "mean_v": mv[b].tolist(), "built": int(m[b]) >= 0})
        return out

    def _restore(self, checkpoints: list) -> None:
        if not any(cp is not None for cp in checkpoints):
            return
        fields = {"x0": self.x0, "z0": self.z0, "x_order": self.x_order,
                  "pair_p": self.pair_p, "pair_q": self.pair_q, "mean_shift": self.mean_shift,
                  "mean_v": self.mean_v}
        arrays = {name: f.to_numpy() for name, f in fields.items()}
        step = self.step_count.to_numpy()
        n_pairs = self.n_pairs.to_numpy()
        for b, cp in enumerate(checkpoints):
            if cp is None:
                continue
            missing = [k for k in self._CHECKPOINT if k not in cp]
            if missing:
                raise ValueError(f"checkpoint of system {b} lacks {missing}")
            step[b] = cp["step"]
            for name in fields:
                values = np.asarray(cp[name])
                arrays[name][b, :len(values)] = values
            n_pairs[b] = len(cp["pair_p"]) if cp.get("built", True) else -1
        for name, f in fields.items():
            f.from_numpy(arrays[name])
        self.step_count.from_numpy(step)
        self.n_pairs.from_numpy(n_pairs)

    def advance(self, n_frames: int) -> np.ndarray:
        """Advance every system by up to ``n_frames`` frames; frames done per system.

        The frame buffer grows to ``n_frames`` if it is shorter (no recompilation).
        """
        n_frames = int(n_frames)
        if n_frames < 1:
            raise ValueError(f"n_frames = {n_frames} is invalid: it must be >= 1")
        if n_frames > self.K:
            self.K = n_frames
            self._frames = np.zeros((self.B, self.K, 2, self.NM, 2), dtype=self.record_dtype)
            if self.rough:
                self._spin_frames = np.zeros((self.B, self.K, self.NM), dtype=self.record_dtype)
        self._advance(n_frames, self._frames, self._spin_frames)
        return self.frames_done.to_numpy()

    def profile_part(self, part: str, reps: int) -> None:
        """Run one part of a step (``PROFILE_PARTS``) ``reps`` times on system 0's state.

        For timing only (``benchmarks/step_profile.py``): a part alone is not a step, so the
        state it leaves is not a trajectory of the model; ``load`` a state again afterwards.
        """
        if part not in PROFILE_PARTS:
            raise ValueError(f"part = {part!r} is invalid: it must be one of {PROFILE_PARTS}")
        self._profile_part(PROFILE_PARTS.index(part), int(reps))

    def release_frames(self):
        """Drop the frame buffer (a kept engine then holds no frame memory until it runs)."""
        self.K = 0
        self._frames = np.zeros((self.B, 0, 2, self.NM, 2), dtype=self.record_dtype)
        if self.rough:
            self._spin_frames = np.zeros((self.B, 0, self.NM), dtype=self.record_dtype)

    def frames(self):
        """Frames of the last ``advance``: position and velocity, (B, K, NM, 2) each, and the
        angular velocity (B, K, NM) [rad/s] (None for a smooth engine).

        Read-only views of the engine's buffer, valid until the next ``advance``: copy what
        you keep.
        """
        pos, vel = self._frames[:, :, 0], self._frames[:, :, 1]
        spin = self._spin_frames[:, :self.K] if self.rough else None
        for view in (pos, vel, spin):
            if view is not None:
                view.flags.writeable = False
        return pos, vel, spin

    def state(self):
        """Engine state, float64: position (B, NM, 2) [m], velocity (B, NM, 2) [m/s] and
        angular velocity (B, NM) [rad/s] (zeros for a smooth engine)."""
        pos = np.stack([self.x.to_numpy(), self.z.to_numpy()], axis=-1).astype(np.float64)
        vel = np.stack([self.vx.to_numpy(), self.vz.to_numpy()], axis=-1).astype(np.float64)
        spin = (self.w.to_numpy().astype(np.float64) if self.rough
                else np.zeros(pos.shape[:2]))
        return pos, vel, spin

    def neighbour_pairs(self, b: int) -> np.ndarray:
        """Rebuild the lists now and return system ``b``'s listed pairs, (P, 2) int."""
        self._rebuild_lists()
        return self.current_pairs(b)

    def current_pairs(self, b: int) -> np.ndarray:
        """System ``b``'s pair list as the last step used it (no rebuild), (P, 2) int."""
        m = max(int(self.n_pairs.to_numpy()[b]), 0)
        return np.column_stack([self.pair_p.to_numpy()[b, :m], self.pair_q.to_numpy()[b, :m]])

    def status_info(self):
        return (self.status.to_numpy(), self.status_particle.to_numpy(),
                self.status_value.to_numpy(), self.step_count.to_numpy())

    def counter_values(self) -> list[dict]:
        c = self.counters.to_numpy()
        return [{name: float(c[b, k]) for k, name in enumerate(COUNTER_NAMES)}
                for b in range(self.B)]

    def free(self):
        """Release the fields (the kernels of this engine become unusable)."""
        if self._snode_tree is not None:
            self._snode_tree.destroy()
            self._snode_tree = None
