"""The tree neighbour search (csrc/tree.c) against a brute-force numpy search.

For every particle i, the tree's neighbours of x_i with radius h_i must be exactly
{j : r_ij < h_i} (gather) and {j : r_ij < h_i or r_ij < h_j} (gather + scatter), with
r_ij the minimum-image distance in periodic builds. The comparison is exact: the brute
force forms r^2 = dx_0^2 + dx_1^2 + ... in the C code's order, so both round alike.
"""
import numpy as np
import pytest

from conftest import SHOCKTUBE
from sph.run import PHYSICS_KEYS, make_particles

BUILDS = {
    "1d": "-DONE_D_SHOCKTUBE -DOMP=2",
    "1d-periodic": "-DONE_D_SHOCKTUBE -DPERIODIC=1.0 -DOMP=2",
    "2d-periodic": "-DTWO_D_KH -DOMP=2",  # the KH scene is always periodic
    "3d": "-DTHREE_D_SEDOV -DOMP=2",
    "3d-periodic": "-DTHREE_D_SEDOV -DPERIODIC=1.0 -DOMP=2",
}
NPART = 3000
MEAN_NEIGHBOURS = 25  # typical gather count for the median h
H_SPREAD = 3.0        # h varies by this factor across particles
VOLUME = {1: 2.0, 2: np.pi, 3: 4.0 * np.pi / 3.0}


@pytest.fixture(scope="module", params=list(BUILDS))
def module(request, build):
    return build(BUILDS[request.param]).module()


def positions(module, rng):
    """Uniform particles, a dense clump, coincident points, and (periodic) particles
    pressed against every face of the box, including exactly on BOXMIN."""
    dim = module.DIMENSION
    if module.BOXSIZE:
        lo, size = module.BOXMIN, module.BOXSIZE
    else:
        lo, size = -0.5, 1.0
    n_clump, n_same = NPART // 5, 16  # 16 coincident > LEAF_SIZE 12: deepest splits
    pos = lo + size * rng.random((NPART, dim))
    centre = lo + size * rng.uniform(0.3, 0.7, dim)
    pos[:n_clump] = centre + 0.02 * size * rng.standard_normal((n_clump, dim))
    pos[n_clump:n_clump + n_same] = pos[n_clump + n_same]
    if module.BOXSIZE:
        pos[:n_clump] = lo + np.mod(pos[:n_clump] - lo, size)  # wrap any far tail inside
        edge = slice(n_clump + n_same + 1, n_clump + n_same + 1 + NPART // 10)
        k = np.arange(edge.stop - edge.start)
        axis = rng.integers(0, dim, len(k))
        depth = 0.01 * size * rng.random(len(k))
        near_top = k % 2 == 0
        pos[edge][near_top, axis[near_top]] = np.nextafter(lo + size, lo) - depth[near_top]
        low = ~near_top
        pos[edge][low, axis[low]] = lo + depth[low]
        pos[edge.start, 0] = lo                        # exactly on the lower face
        pos[edge.start + 1, 0] = np.nextafter(lo + size, lo)  # just inside the upper one
        assert np.all(pos >= lo) and np.all(pos < lo + size)
        for face in (pos < lo + 0.01 * size, pos >= lo + 0.99 * size):
            assert face.sum() >= NPART // 25  # many points hug each face
    return pos


def smoothing_lengths(module, rng):
    dim = module.DIMENSION
    size = module.BOXSIZE or 1.0
    density = NPART / size**dim
    h0 = (MEAN_NEIGHBOURS / (VOLUME[dim] * density)) ** (1.0 / dim)
    h = h0 * np.exp(rng.uniform(-0.5, 0.5, NPART) * np.log(H_SPREAD))
    if module.BOXSIZE:
        assert h.max() < 0.5 * size  # minimum image is the only image
    return h


def brute_force(pos, h, scatter, boxsize):
    """Sorted IDs of all j with r_ij < h_i (or r_ij < h_j with scatter), per i."""
    out = []
    for i in range(len(pos)):
        dx = pos[i] - pos
        if boxsize:
            dx = np.where(dx > 0.5 * boxsize, dx - boxsize,
                          np.where(dx < -0.5 * boxsize, dx + boxsize, dx))
        r2 = np.zeros(len(pos))
        for d in range(pos.shape[1]):
            r2 = r2 + dx[:, d] * dx[:, d]
        inside = r2 < h[i] * h[i]
        if scatter:
            inside |= r2 < h * h
        out.append(np.nonzero(inside)[0])
    return out


def particle_array(module, pos, h):
    particles = np.zeros(len(pos), dtype=module.particle_dtype())
    particles["Pos"] = pos
    particles["Hsml"] = h
    particles["Mass"] = 1.0
    particles["ID"] = np.arange(len(pos))
    return particles


@pytest.mark.parametrize("scatter", [False, True], ids=["gather", "gather+scatter"])
def test_neighbours_equal_brute_force(module, scatter):
    rng = np.random.default_rng(20240611)
    pos, h = positions(module, rng), smoothing_lengths(module, rng)
    particles = particle_array(module, pos, h)
    found = module.neighbours(particles, np.ascontiguousarray(pos), h, scatter)
    # the array is now in tree order; positions and h travel with their IDs
    order = particles["ID"]
    assert sorted(order) == list(range(NPART))
    assert np.array_equal(particles["Pos"], pos[order])
    assert np.array_equal(particles["Hsml"], h[order])

    expected = brute_force(pos, h, scatter, module.BOXSIZE)
    wrong = [i for i in range(NPART) if not np.array_equal(found[i], expected[i])]
    assert not wrong, (f"{len(wrong)} particles with wrong neighbours, e.g. ID {wrong[0]}: "
                       f"missing {np.setdiff1d(expected[wrong[0]], found[wrong[0]])}, "
                       f"extra {np.setdiff1d(found[wrong[0]], expected[wrong[0]])}")
    counts = np.array([len(e) for e in expected])
    assert counts.min() >= 1  # each particle finds itself
    if module.BOXSIZE:
        # the search really crossed the periodic faces: some pairs are only
        # neighbours through the minimum image
        plain = brute_force(pos, h, scatter, None)
        assert sum(len(p) for p in plain) < counts.sum()


def test_tree_order_moves_whole_particles(module):
    """The build permutes the particles into tree order through a buffer smaller than
    a particle, a slab of their bytes at a time (tree.c): afterwards every particle
    must be whole, byte for byte, whatever its fields hold.  More particles than
    PARALLEL_MIN, so that the threads share the slabs."""
    rng = np.random.default_rng(11)
    n = module.PARALLEL_MIN_PARTICLES + 1000
    particles = np.zeros(n, dtype=module.particle_dtype())
    raw = particles.view(np.uint8).reshape(n, -1)
    raw[:] = rng.integers(0, 256, raw.shape, dtype=np.uint8)
    lo, size = (module.BOXMIN, module.BOXSIZE) if module.BOXSIZE else (-0.5, 1.0)
    particles["Pos"] = lo + size * rng.random((n, module.DIMENSION))
    particles["Hsml"] = 0.01 * size
    particles["ID"] = rng.permutation(n)
    before = particles.copy()
    module.neighbours(particles, np.zeros((1, module.DIMENSION)), np.array([0.1]), False)
    assert not np.array_equal(particles["ID"], before["ID"])  # it did reorder
    by_id = np.argsort(particles["ID"]), np.argsort(before["ID"])
    assert particles[by_id[0]].tobytes() == before[by_id[1]].tobytes()


def test_queries_away_from_particles(module):
    """Gather around arbitrary points (not particle positions), with varied radii."""
    rng = np.random.default_rng(7)
    pos, h = positions(module, rng), smoothing_lengths(module, rng)
    particles = particle_array(module, pos, h)
    lo, size = (module.BOXMIN, module.BOXSIZE) if module.BOXSIZE else (-0.6, 1.2)
    queries = lo + size * rng.random((500, module.DIMENSION))
    radius = np.sort(h)[rng.integers(0, NPART, 500)] * rng.uniform(0.2, 2.0, 500)
    found = module.neighbours(particles, queries, radius, False)
    for q in range(len(queries)):
        dx = queries[q] - pos
        if module.BOXSIZE:
            b = module.BOXSIZE
            dx = np.where(dx > 0.5 * b, dx - b, np.where(dx < -0.5 * b, dx + b, dx))
        r2 = np.zeros(NPART)
        for d in range(module.DIMENSION):
            r2 = r2 + dx[:, d] * dx[:, d]
        assert np.array_equal(found[q], np.nonzero(r2 < radius[q] * radius[q])[0]), q


# ------------------------------------------------------- force pass without gather lists

HEAVY = 12.0  # mass factor of one particle: 31 neighbours inside its h, for 26 slots


def initial_forces(module, heavy):
    """Accelerations at t = 0 of the course's shock tube (Ngrid 400), in ID order, with
    particle 60 (x = -0.35) `heavy` times heavier."""
    particles, given = make_particles(module, "ONE_D_SHOCKTUBE", SHOCKTUBE)
    particles["Mass"][60] *= heavy
    physics = {k: SHOCKTUBE[k] for k in PHYSICS_KEYS if k in SHOCKTUBE}
    module.Run(particles, physics, 0.0, given, 1e-12)  # density and forces at t = 0
    return particles[np.argsort(particles["ID"])]


def test_force_pass_walks_the_tree_when_a_gather_list_overflows(build):
    """The density pass keeps each particle's gather list in a row of 2 Nngb + 16
    slots; a particle with more neighbours inside its h makes the force pass walk the
    tree instead (hydro.c).  A heavy particle has that many: away from it (3 of its h)
    the forces must be those of the same tube without it, which uses the lists -- the
    same pair terms summed in another order, so equal to round-off (1e-13 of the
    largest acceleration: some 30 terms of at most that size, each rounded to 1e-16
    of it; a missing or doubled pair would be of order 1) -- and every
    pair force must still cancel its partner (total momentum change 0 to round-off)."""
    module = build("-DONE_D_SHOCKTUBE -DOMP=2").module()
    lists, walk = initial_forces(module, 1.0), initial_forces(module, HEAVY)
    room = 2 * SHOCKTUBE["Nngb"] + 16  # the rows' first capacity (density.c)
    assert walk["NumNgb"][60] > room  # the list overflowed: the tree walk was used
    assert lists["NumNgb"].max() <= room
    scale = np.abs(lists["Acc"]).max()
    far = np.abs(walk["Pos"][:, 0] - walk["Pos"][60, 0]) > 3.0 * walk["Hsml"][60]
    assert far.sum() > len(far) // 2
    np.testing.assert_allclose(walk["Acc"][far], lists["Acc"][far], rtol=0, atol=1e-13 * scale)
    momentum = np.sum(walk["Mass"][:, None] * walk["Acc"], axis=0)
    assert np.all(np.abs(momentum) <= 1e-12 * np.sum(walk["Mass"][:, None] * np.abs(walk["Acc"])))
