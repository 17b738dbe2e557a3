"""-DIAD: linear-exact gradients by the integral approach (Garcia-Senz, Cabezon &
Escartin 2012) in standard SPH's force (csrc/density.c, csrc/hydro.c).

The velocity gradient of a linear field is exact to round-off on disordered particles,
where the kernel-gradient estimate of standard SPH is not; the force keeps momentum to
round-off and the energy to the leapfrog's error, which falls as dt^2.
"""
import os

import numpy as np
import pytest

from conftest import SHOCKTUBE, scene_params, write_param
from sph.run import PHYSICS_KEYS
from sph.snapshot import read_snapshot

KH_IAD_OPT = "-DTWO_D_KH -DREDUCEVISC -DAC -DWENDLAND_C4 -DIAD -DOMP=2"
KH_IAD = scene_params("kh/kh_mcnally_iad.param", "TWO_D_KH REDUCEVISC AC WENDLAND_C4 IAD",
                      Ngrid=32, MaxTime=0.5, DtOutput=0.05)
TUBE_IAD_OPT = "-DONE_D_SHOCKTUBE -DIAD -DOMP=2"

# dimension -> (the IAD build, the same options without IAD, the scene's parameters)
GRADIENT_BUILDS = {
    1: (TUBE_IAD_OPT, "-DONE_D_SHOCKTUBE -DOMP=2", SHOCKTUBE),
    2: (KH_IAD_OPT, "-DTWO_D_KH -DREDUCEVISC -DAC -DWENDLAND_C4 -DOMP=2", KH_IAD),
    3: ("-DTHREE_D_SEDOV -DIAD -DOMP=2", "-DTHREE_D_SEDOV -DOMP=2",
        scene_params("sedov/sedov.param")),
}
CELLS = {1: 200, 2: 32, 3: 12}  # lattice cells per side: 200, 1024, 1728 particles
NGB = {1: 6.0, 2: 50.0, 3: 48.0}


def linear_field(dim):
    """v = M x + b with M neither symmetric nor traceless, so that the divergence,
    the curl and the shear are all tested."""
    rng = np.random.default_rng(7)
    return rng.uniform(-1.0, 1.0, (dim, dim)), rng.uniform(-1.0, 1.0, dim)


def curl_norm(m):
    """|curl v| of v = M x + b: 0 in 1-D, |M_yx - M_xy| in 2-D, the vector's norm in 3-D."""
    antisymmetric = m - m.T
    return np.sqrt(0.5 * np.sum(antisymmetric * antisymmetric))


def gradients_at_t0(module, dim, scene):
    """The density pass (and force) of Run at t = 0 on a lattice of [-0.5, 0.5)^D (the
    KH box [0, 1)^2) whose points are moved by up to 0.3 of a spacing, carrying the
    linear velocity field; returns the particles in ID order and where the field is
    linear over their whole kernel: everywhere in the tube and the Sedov box, which end
    at their faces, but in the periodic KH box only more than h from its faces."""
    n = CELLS[dim]
    lo = module.BOXMIN if module.BOXSIZE else -0.5
    axis = lo + (np.arange(n) + 0.5) / n
    grid = np.meshgrid(*([axis] * dim), indexing="ij")
    pos = np.column_stack([g.ravel() for g in grid])
    pos += 0.3 / n * np.random.default_rng(3).uniform(-1.0, 1.0, pos.shape)
    m, b = linear_field(dim)
    particles = np.zeros(len(pos), dtype=module.particle_dtype())
    particles["Pos"] = pos
    particles["Vel"] = (pos @ m.T + b).reshape(particles["Vel"].shape)
    particles["Mass"] = 1.0 / len(pos)
    particles["Hsml"] = 2.0 / n
    particles["Entropy"] = 1.0
    particles["ID"] = np.arange(len(pos))
    if "Alpha" in particles.dtype.names:
        particles["Alpha"] = 1.0
    physics = {k: scene[k] for k in PHYSICS_KEYS if k in scene}
    physics["Nngb"] = NGB[dim]
    module.Run(particles, physics, 0.0, "u", 1e-12)
    particles = particles[np.argsort(particles["ID"])]
    inner = np.ones(len(pos), dtype=bool)
    if module.BOXSIZE:
        h = particles["Hsml"][:, None]
        inner = np.all((pos > lo + h) & (pos < lo + 1.0 - h), axis=1)
        assert inner.sum() >= len(pos) // 4
    return particles, inner


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_linear_velocity_gradient_is_exact(build, dim):
    """On the disordered lattice, VelGrad = M to round-off: the sums over some 6-50
    neighbours and the inverse of the moment matrix, whose condition number is of order
    1 on a lattice moved by 0.3 of a spacing, lose a few digits at most (measured 2e-15
    of |M| in 2-D); 1e-12 of |M| is the bound.  The div v of standard SPH's kernel
    gradient on the same particles is wrong at first order in the disorder (measured
    7e-2 of |M| in 2-D with the Wendland kernel): at least 1e-3 of |M| is required."""
    iad_opt, plain_opt, scene = GRADIENT_BUILDS[dim]
    m, _ = linear_field(dim)
    scale = np.abs(m).max()
    iad, inner = gradients_at_t0(build(iad_opt).module(), dim, scene)
    grad = iad["VelGrad"].reshape(-1, dim, dim)[inner]
    np.testing.assert_allclose(grad, np.broadcast_to(m, grad.shape), rtol=0,
                               atol=1e-12 * scale)
    np.testing.assert_allclose(iad["DivVel"][inner], np.trace(m), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(iad["CurlVel"][inner], curl_norm(m), rtol=0,
                               atol=1e-12 * scale)
    # the stored matrix is the moment matrix's inverse: symmetric positive definite
    assert np.all(iad["GradMatrix"].reshape(len(iad), -1)[inner][:, :dim] > 0)

    plain, _ = gradients_at_t0(build(plain_opt).module(), dim, scene)
    assert np.abs(plain["DivVel"][inner] - np.trace(m)).max() > 1e-3 * scale


def conservation(folder, base):
    """The conservation log's momentum change over sum m |v| at the start, and the
    largest |E/E0 - 1|."""
    log = np.loadtxt(os.path.join(folder, base + "_conservation.txt"), ndmin=2)
    momentum = log[:, 3:-2]
    return np.abs(momentum - momentum[0]).max(), np.abs(log[:, -1]).max()


CONSERVATION_CASES = {
    "tube": (TUBE_IAD_OPT, dict(SHOCKTUBE, OutputFileBase="tube"), 1),
    "kh": (KH_IAD_OPT, dict(KH_IAD, OutputFileBase="kh"), 2),
    # the best KH set: IAD with Cullen & Dehnen's switch and the Wendland C6 kernel
    "kh-best": ("-DTWO_D_KH -DCULLEN_DEHNEN -DWENDLAND_C6 -DIAD -DOMP=2",
                scene_params("kh/kh_mcnally_best.param",
                             "TWO_D_KH CULLEN_DEHNEN WENDLAND_C6 IAD", OutputFileBase="kh",
                             Ngrid=32, MaxTime=0.5, DtOutput=0.05), 2),
}


@pytest.mark.parametrize("case", list(CONSERVATION_CASES))
def test_momentum_to_round_off_and_energy_to_the_time_step_error(build, tmp_path, case):
    """A_ji = -A_ij: the pair forces cancel, so the total momentum changes by round-off
    only (1e-13 of sum m|v| at the end, equal masses: the log's %.17g sums of some 10^3 terms, each of 1e-16 of
    that).  The entropy rate carries the difference between the pair forces' work and
    P/rho^2 drho/dt (hydro.c), so that what is left of the energy change is the
    leapfrog's, of second order in dt: halving CourantFac must divide it by more than
    2.5 (4 for dt^2; measured 3.8 in the tube, 3.4 in KH).  Without that term the
    energy error does not fall with dt (tried: 1.11e-4 and 1.14e-4 in the tube at
    CourantFac 0.25 and 0.125).  Measured max |E/E0 - 1| at CourantFac 0.25: 1.0e-5
    (tube, Ngrid 400, t = 0.1), 9.7e-6 (KH McNally, Ngrid 32, t = 0.5), 1.7e-5 (the
    best KH set, ratio 3.7); bound 1e-4."""
    opt, values, dim = CONSERVATION_CASES[case]
    errors = {}
    for courant in (0.25, 0.125):
        folder = str(tmp_path / str(courant))
        os.makedirs(folder)
        base = values["OutputFileBase"]
        write_param(folder, base + ".param", **dict(values, CourantFac=courant))
        result = build(opt).run(base + ".param", folder)
        assert result.returncode == 0, result.stderr
        dp, de = conservation(folder, base)
        cols = read_snapshot(os.path.join(folder, base + "_10.txt"))[1]  # the tube starts at rest
        speed = np.abs(cols["v"]) if dim == 1 else np.hypot(cols["vx"], cols["vy"])
        mass = np.loadtxt(os.path.join(folder, base + "_conservation.txt"), ndmin=2)[0, 2]
        assert dp < 1e-13 * mass * speed.mean(), (courant, dp)
        errors[courant] = de
    assert errors[0.25] < 1e-4, errors
    assert errors[0.25] > 2.5 * errors[0.125], errors
