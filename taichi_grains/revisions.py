"""The engines' revisions: bumped whenever a change of an engine changes trajectories.

Recorded in every output; a sweep refuses to resume across a revision, and results of another
revision are not reused (their finished points would no longer match new ones). What each
revision changed, and by how much, is in CHANGELOG.md.
"""

# The 2D engine (engine/, a config without a depth).
# 3 -> 4: round-off-level changes for speed (one reciprocal for the contact normal, the
# approach test on g . dr, no residual push below 64 eps d^2 after a back-off, the rebuild
# shift predicted from the last step); the physics is unchanged (README, "Engine revisions").
# 4 -> 5: rough spheres (friction, spin) added as a separately compiled kernel; smooth
# trajectories are bit for bit those of revision 4 (tested: the friction=None kernel is
# unchanged, and mu = 0 on the rough kernel reproduces it exactly).
# 5 -> 6: positions as functions of time (engine/flight.py: nothing is stored while a particle
# flies) and a rebuild test from a bound kept at impacts (engine/skin_bound.py); the model is
# unchanged, the floating-point path and the rebuild times move (CHANGELOG.md).
ENGINE_REVISION = 6
# The sphere engine (engine/spheres/, a config with a ``depth``) counts its own revisions, so a
# change of its trajectories leaves the 2D engine's results reusable and the other way round;
# a config's ``engine_revision`` is the one that applies to it.
# 1 (recorded as 6 until the split): as built (docs/model.md#spheres-in-three-dimensions).
# 2: the rebuild test without the 0.1 d margin for the coming step's corrections (as in 2D a
# correction counts once it is made) and on the two largest deviations; the cell list sorted
# by cell, so the pairs come in cell order (CHANGELOG.md).
SPHERE_ENGINE_REVISION = 2


def engine_revision(depth):
    """The revision that applies to a config of this ``depth`` (None: the 2D engine's int
    ``ENGINE_REVISION``; a length: ``"spheres-<SPHERE_ENGINE_REVISION>"``)."""
    return ENGINE_REVISION if depth is None else f"spheres-{SPHERE_ENGINE_REVISION}"
