"""Wall candidates: the particles that can touch the bottom or the lid before the list is remade.

The wall sweep (engine/walls.py) visits this list, not all N. The list holds every particle
within WALL_REACH = 2 SKIN d + WALL_SLACK d of touching a wall when it is made. A particle not
listed moves, until the next pair-list build, by at most 2 SKIN d plus the change of the common
shift: by the rebuild bound (engine/skin_bound.py), its deviation from the freely falling frame
is at most T + J_max, which is below SKIN d/2 when the list is made at the start of a step, and
below SKIN d now as long as the pair sweep's corrections have not carried T + J_max to SKIN d
(``outgrown``). So the list holds while that frame and the container have together moved less
than WALL_SLACK d since it was made (docs/model.md#wall-candidates).

It is made again at every pair-list build, whenever that budget is spent, and before a wall
sweep whose pair sweep has outgrown it (then the bound fails too, and the next step builds the
pair list). Wall impacts of different particles are independent, so the result is that of the
sweep over all particles, bit for bit (tests/test_wall_candidates.py).
"""


import taichi as ti

# How far [diameters] the common shift plus the container may move before the list is made
# again.
WALL_SLACK = 0.25


@ti.func
def near_wall(zr, zw, r, height, reach_z):
    """1 if a particle of radius ``r`` at height ``zr`` [m] is within ``reach_z`` [m] of
    touching the bottom (at ``zw``) or the lid (at ``zw + height``), else 0."""
    return ti.select((zr < zw + r + reach_z) | (zr > zw + height - r - reach_z), 1, 0)


@ti.data_oriented
class WallCandidates:
    """The wall-candidate list of one engine's systems (``state``; ``geometry``; the skin
    length SKIN d [m])."""

    def __init__(self, state, geometry, flight, skin_length: float):
        self.s = state
        self.g = geometry
        self.flight = flight
        d = geometry.d
        # WALL_TINY covers the round-off of the tests, f32 storage included.
        self.tiny = 1e-4 * d
        self.skin_length = float(skin_length)
        self.reach = 2.0 * skin_length + WALL_SLACK * d
        self.hold = WALL_SLACK * d - self.tiny

    @ti.func
    def make(self, b, n, zw, s_z, tau, g):
        """Make system ``b``'s list for the container bottom ``zw`` [m] and the frame's z
        shift ``s_z`` [m] at ``tau`` [s] after the flights' origin (gravity ``g``)."""
        s = self.s
        m = 0
        for i in range(n):
            _, zi = self.flight.position(b, i, tau, g)
            near = near_wall(zi, zw, self.g.r, self.g.Lz, self.reach)
            s.wall_flag[b, i] = near
            s.wall_list[b, m] = i  # branch-free compaction: kept if near
            m += near
        s.n_wall[b] = m
        s.wall_ref[b, 0] = s_z
        s.wall_ref[b, 1] = zw

    @ti.func
    def expired(self, b, s_z, zw):
        """True if the list must be made again: none yet, or the frame (``s_z`` [m]) and the
        container (``zw`` [m]) have moved WALL_SLACK d since it was made."""
        s = self.s
        return (s.n_wall[b] < 0
                or ti.abs(s_z - s.wall_ref[b, 0]) + ti.abs(zw - s.wall_ref[b, 1]) >= self.hold)

    @ti.func
    def outgrown(self, b, deviation):
        """True if the list must be made again before the walls: the pair sweep's corrections
        have brought the rebuild bound's ``deviation`` T + J_max [m] (engine/skin_bound.py)
        to SKIN d, past what the list's reach allows for (module docstring)."""
        return deviation >= self.skin_length - self.tiny
