"""CULLEN_DEHNEN: Cullen & Dehnen (2010)'s viscosity switch (csrc/hydro.c).

(a) In a pure shear flow (a slightly disordered lattice) alpha stays near zero: the
    shock indicator needs
    d(div v)/dt < 0, and the shear limiter xi (from the linear-exact velocity gradient,
    csrc/density.c) suppresses what the noise of div v gives; REDUCEVISC's alpha there
    never falls below MinAlpha.
(b) At the shock of the tube alpha rises to most of alpha_max, and stays near zero in
    the undisturbed states, with the global step and with individual steps.
(c) Momentum is conserved to round-off, energy to the level measured.
Thread and restart bit-identity: tests/test_threads.py, tests/test_restart.py.
"""
import os

import numpy as np
import pytest

from conftest import scene_params, write_param
from sph import ics, riemann
from sph import run as runmod
from sph.buildopts import OptError, parse_opt
from sph.params import ParamError, read_params
from sph.snapshot import read_snapshot

KH_CD = "-DTWO_D_KH -DCULLEN_DEHNEN -DAC -DWENDLAND_C4 -DOMP=2"
KH_MM = "-DTWO_D_KH -DREDUCEVISC -DAC -DWENDLAND_C4 -DOMP=2"
TUBE_CD = "-DONE_D_SHOCKTUBE -DCULLEN_DEHNEN -DOMP=2"
TUBE_CD_IT = "-DONE_D_SHOCKTUBE -DCULLEN_DEHNEN -DINDIVIDUAL_TIMESTEPS -DOMP=2"
KH_CD_PARAMS = scene_params("kh/kh_mcnally_cd.param", "TWO_D_KH CULLEN_DEHNEN AC")
KH_MM_PARAMS = scene_params("kh/kh_mcnally_wendland.param", "TWO_D_KH REDUCEVISC AC")
TUBE_CD_PARAMS = scene_params("shocktube/shock_cd.param", "CULLEN_DEHNEN")

SHEAR_NGRID = 32
SHEAR_TIMES = (0.25, 0.5)  # 0.5: the fastest rows have crossed the box
# of the lattice spacing: without it the rows slide past each other so smoothly that
# even alpha without its shear limiter stays below 1e-3, and the test could not fail
SHEAR_JITTER = 0.02


def shear_flow(module, params):
    """A uniform-density periodic shear flow, vx = 0.5 sin(2 pi y), vy = 0, P = 2.5 on a
    square lattice, each particle moved by up to SHEAR_JITTER spacings: a steady
    solution of the Euler equations with div v = 0, no seed, no interface, and the
    noise of a disordered particle set in div v."""
    n = SHEAR_NGRID
    x, y = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n)
    p = np.zeros(n * n, dtype=module.particle_dtype())
    jitter = np.random.default_rng(1).uniform(-SHEAR_JITTER, SHEAR_JITTER, (n * n, 2)) / n
    p["Pos"] = np.mod(np.column_stack([x.ravel(), y.ravel()]) + jitter, 1.0)
    p["Vel"][:, 0] = 0.5 * np.sin(2.0 * np.pi * p["Pos"][:, 1])
    p["Mass"] = 1.0 / (n * n)
    p["Hsml"] = ics.hsml_guess(1.0 / (n * n), 1.0, params["Nngb"], 2)
    p["Entropy"] = 2.5  # P, made A by the core
    p["ID"] = np.arange(n * n)
    runmod.set_initial_alpha(p, params)
    return p


def shear_alphas(build, opt, params):
    """alpha of every particle at SHEAR_TIMES."""
    module = build(opt).module()
    particles = shear_flow(module, params)
    physics = {k: params[k] for k in runmod.PHYSICS_KEYS if k in params}
    sim = module.Run(particles, physics, 0.0, "P", 1e-12)
    alphas = []
    for t in SHEAR_TIMES:
        sim.evolve(t)
        alphas.append(particles["Alpha"].copy())
    return alphas


def test_alpha_stays_low_in_a_pure_shear_flow(build):
    """Cullen & Dehnen's alpha: in 99% of the particles below 0.05 (a twentieth of
    alpha_max; Tricco 2019 finds SPH's KH convergent once the viscosity is that low;
    with MinAlpha 0 all of it comes from the switch), 0.01 on average.  Measured at
    t = 0.25, 0.5: 99th percentile 0.030, 0.016, mean 0.0022, 0.0017, the largest
    0.043, 0.031 (at t = 1: 0.020, 0.0016 and 0.051, a few particles, which is why the
    bound is on the percentile).  The same build with the limiter xi set to 1 gives
    99th percentiles 0.080, 0.071 and means 0.037, 0.032: both bounds fail without it.
    REDUCEVISC's alpha sits at MinAlpha (0.1) or above everywhere."""
    cd = shear_alphas(build, KH_CD, KH_CD_PARAMS)
    mm = shear_alphas(build, KH_MM, KH_MM_PARAMS)
    for t, a_cd, a_mm in zip(SHEAR_TIMES, cd, mm):
        print(f"\nshear t = {t}: CULLEN_DEHNEN alpha 99th percentile "
              f"{np.percentile(a_cd, 99):.3g} mean {a_cd.mean():.3g} max {a_cd.max():.3g}; "
              f"REDUCEVISC alpha min {a_mm.min():.3g} mean {a_mm.mean():.3g}")
        assert np.percentile(a_cd, 99) < 0.05, t
        assert a_cd.mean() < 0.01, t
        assert a_mm.min() >= KH_MM_PARAMS["MinAlpha"], t


def run_tube(variant, folder):
    os.makedirs(folder, exist_ok=True)
    write_param(folder, "shock_cd.param", **TUBE_CD_PARAMS)
    result = variant.run("shock_cd.param", folder)
    assert result.returncode == 0, result.stderr
    return folder


def tube_snapshot(folder, k):
    return read_snapshot(os.path.join(folder, f"shock_cd_{k}.txt"))[1]


def wave(name, t):
    st = riemann.SHOCKTUBE
    return riemann.wave_positions(t, st["left"], st["right"], st["gamma"])[name]


def free_end_reach(t):
    """How far the rarefactions from the tube's free ends (x = -0.5, 0.5) have come in
    by t: the sound speed of the state there."""
    st, gamma = riemann.SHOCKTUBE, riemann.SHOCKTUBE["gamma"]
    left, right = st["left"], st["right"]  # (rho, v, P)
    return (np.sqrt(gamma * left[2] / left[0]) * t, np.sqrt(gamma * right[2] / right[0]) * t)


@pytest.fixture(scope="module")
def tubes(build, build_individual, tmp_path_factory):
    """The tube's run folders with the global and with individual steps (in every
    interval: the build would choose the global step here, conftest)."""
    return {name: run_tube(variant, str(tmp_path_factory.mktemp(name)))
            for name, variant in (("global", build(TUBE_CD)),
                                  ("individual", build_individual(TUBE_CD_IT)))}


@pytest.mark.parametrize("steps", ["global", "individual"])
def test_alpha_rises_at_the_shock_only(tubes, steps):
    """At t = 0.02, 0.05 and 0.1: within 3 h of the exact shock the largest alpha above
    half of alpha_max (measured 0.67 at t = 0.1: with 5 neighbours the shock is 2-3 h
    wide, and alpha_loc = h^2 A / (c^2 + h^2 A) reaches alpha_max only for
    h^2 A >> c^2).  In the undisturbed states, more than 5 h from the shock or the
    rarefaction's head and from the rarefactions of the tube's free ends, below 0.05
    (a twentieth of alpha_max; the Morris-Monaghan floor is 0.1; measured at most
    0.039, at t = 0.1 at x = -0.34, in the weak compression pulse, rho 1.04, that the
    left free end sends in ahead of its rarefaction): on the right side
    only until t = 0.05, when the free end's rarefaction comes within 10 h of the
    shock.  Behind the shock alpha decays over ViscDecayLength h / c: the shocked gas
    is not tested."""
    folder = tubes[steps]
    alpha_max = TUBE_CD_PARAMS["ArtBulkViscConst"]
    for k in (2, 5, 10):
        cols = tube_snapshot(folder, k)
        t = 0.01 * k
        x, alpha, h = cols["x"], cols["alpha"], cols["h"]
        shock, head = wave("right_shock", t), wave("left_head", t)
        reach_left, reach_right = free_end_reach(t)
        near = np.abs(x - shock) < 3.0 * h
        left = (x < head - 5.0 * h) & (x > -0.5 + reach_left + 5.0 * h)
        right = (x > shock + 5.0 * h) & (x < 0.5 - reach_right - 5.0 * h)
        print(f"\nt = {t}: alpha near the shock {alpha[near].max():.3g}, left state "
              f"{alpha[left].max():.3g} ({left.sum()} particles), right state "
              f"{alpha[right].max() if right.any() else 0:.3g} ({right.sum()})")
        assert near.sum() >= 3 and left.sum() >= 10
        assert alpha[near].max() > 0.5 * alpha_max
        assert alpha[left].max() < 0.05
        if k <= 5:
            assert right.sum() >= 5
            assert alpha[right].max() < 0.05


def conservation_log(folder, base):
    return np.loadtxt(os.path.join(folder, base + "_conservation.txt"), ndmin=2)


def test_conservation(build, tubes, tmp_path):
    """Momentum: the pair forces are antisymmetric (alpha_ij = (alpha_i + alpha_j)/2),
    so the total stays at round-off of sum m|v|.  Energy: the viscosity's heating
    balances its work pair by pair; what remains is the leapfrog's error with the
    entropy formulation, measured 3.0e-6 (tube, t = 0.1) and 4.5e-6 (McNally KH at
    Ngrid 64, t = 1.5); bound 3e-5, ten times those and as REDUCEVISC's runs keep it
    (tests/test_options.py)."""
    tube = tubes["global"]
    log = conservation_log(tube, "shock_cd")
    cols = tube_snapshot(tube, 10)
    m = 1.0 / TUBE_CD_PARAMS["Ngrid"]  # equal masses, rho_L / Ngrid
    assert abs(np.sum(m * cols["v"])) < 1e-13 * np.sum(m * np.abs(cols["v"]))
    assert np.max(np.abs(log[:, -1])) < 3e-5  # the relative energy change

    kh = str(tmp_path / "kh")
    os.makedirs(kh)
    write_param(kh, "kh.param", **dict(KH_CD_PARAMS, OutputFileBase="kh", Ngrid=32,
                                      MaxTime=0.5, DtOutput=0.25))
    result = build(KH_CD).run("kh.param", kh)
    assert result.returncode == 0, result.stderr
    log = conservation_log(kh, "kh")
    cols = read_snapshot(os.path.join(kh, "kh_2.txt"))[1]
    # columns time step mass px py energy rel_energy_change; px is not 0: the layers'
    # masses differ; round-off of sum m|v| (equal masses, mass / N each)
    sum_mv = log[0, 2] * np.mean(np.abs(cols["vx"]) + np.abs(cols["vy"]))
    assert np.all(np.abs(log[:, 3:5] - log[0, 3:5]) < 1e-13 * sum_mv)
    assert np.max(np.abs(log[:, -1])) < 3e-5


@pytest.mark.parametrize("other", ["REDUCEVISC", "GSPH"])
def test_build_refuses_another_alpha_or_no_viscosity(other):
    """Two switches for one alpha, or a switch without a viscosity: refused before any
    compilation, naming both OPT lines."""
    with pytest.raises(OptError) as err:
        parse_opt(f"-DTWO_D_KH -DCULLEN_DEHNEN -D{other}")
    assert "'OPT += -DCULLEN_DEHNEN'" in str(err.value)
    assert f"'OPT += -D{other}'" in str(err.value)


def test_switch_parameters_belong_to_either_alpha_switch(tmp_path):
    """MinAlpha and ViscDecayLength: read by CULLEN_DEHNEN builds, and a build with
    neither switch names both flags."""
    path = write_param(str(tmp_path), "shock_cd.param", **TUBE_CD_PARAMS)
    assert read_params(path, {"ONE_D_SHOCKTUBE", "CULLEN_DEHNEN"})["MinAlpha"] == 0.0
    with pytest.raises(ParamError) as err:
        read_params(path, {"ONE_D_SHOCKTUBE"})
    assert "-DREDUCEVISC or -DCULLEN_DEHNEN" in str(err.value)
