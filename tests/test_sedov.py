"""The 3-D Sedov blast: initial conditions, the three runs of the slides and the GSPH
run against the Sedov-Taylor solution, conservation and thread determinism.

The runs use Ngrid 24 (13824 particles, ~10-20 s each on 2 cores) rather than the
parameter files' 32: at 24 the shock sits ~4.5 smoothing lengths out, enough to
measure its radius to a bin width (0.01 = 3% of r_s).
"""
import os

import numpy as np
import pytest

from conftest import scene_params, write_param
from sph import ics, sedov_exact
from sph.compare import radial_errors, shock_radius_estimates
from sph.snapshot import read_snapshot

BUILDS = {"sedov": "-DTHREE_D_SEDOV -DOMP=2",
          "sedov2": "-DTHREE_D_SEDOV -DREDUCEVISC -DOMP=2",
          "sedov3": "-DTHREE_D_SEDOV -DREDUCEVISC -DAC -DOMP=2",
          "sedov_gsph": "-DTHREE_D_SEDOV -DGSPH -DOMP=2"}
OPTIONS = {"sedov": "", "sedov2": "REDUCEVISC", "sedov3": "REDUCEVISC AC",
           "sedov_gsph": "GSPH"}
SLIDES = ("sedov", "sedov2", "sedov3")
NGRID = 24
R_SHOCK = sedov_exact.shock_radius(0.04, E=1.0, rho0=1.0, gamma=5 / 3, dim=3)


def sedov_params(name, **changes):
    return scene_params(f"sedov/{name}.param", OPTIONS[name], **changes)


def test_initial_conditions_lattice_and_energy():
    params = sedov_params("sedov", Ngrid=16)
    ic = ics.sedov(params)
    n = 16 ** 3
    assert len(ic["mass"]) == n and np.all(ic["mass"] == 1.0 / n)  # equal masses, rho = 1
    assert np.all(np.abs(ic["pos"]) < 0.5)
    spacing = np.diff(np.unique(ic["pos"][:, 0]))
    assert np.allclose(spacing, 1.0 / 16, rtol=0, atol=1e-15)  # a cubic lattice
    thermal = np.sum(ic["mass"] * ic["u"])
    ambient = ics.SEDOV_AMBIENT_PRESSURE / (params["Gamma"] - 1.0)  # times total mass 1
    assert thermal == pytest.approx(1.0 + ambient, rel=1e-12)  # E = 1 deposited exactly
    hot = ic["u"] > 10 * ambient
    assert np.all(np.sqrt(np.sum(ic["pos"][hot] ** 2, axis=1)) < ic["h"][0])  # within h_0


@pytest.fixture(scope="module")
def runs(build, tmp_path_factory):
    out = {}
    for name, opt in BUILDS.items():
        folder = str(tmp_path_factory.mktemp(name))
        write_param(folder, name + ".param", **sedov_params(name, Ngrid=NGRID))
        result = build(opt).run(name + ".param", folder)
        assert result.returncode == 0, result.stderr
        out[name] = folder
    return out


def snapshot(folder, name, k):
    return read_snapshot(os.path.join(folder, f"{name}_{k}.txt"))[1]


@pytest.mark.parametrize("name", ["sedov", "sedov2", "sedov_gsph"])
def test_shock_radius_within_five_percent(runs, name):
    cols = snapshot(runs[name], name, 4)
    est = shock_radius_estimates(cols["r"], cols["rho"])
    # the outer half maximum of the binned density: the shock front, smeared by h;
    # 5% is the acceptance (bin width 0.01 = 3% of r_s)
    assert abs(est["half_max"] / R_SHOCK - 1.0) < 0.05


def test_conduction_moves_shock_ahead(runs):
    """The slides' sedov3 result: with AC heat leaks outwards and the shock front runs
    ahead of the exact one, further than without conduction."""
    plain = shock_radius_estimates(*(snapshot(runs["sedov"], "sedov", 4)[k] for k in ("r", "rho")))
    ac = shock_radius_estimates(*(snapshot(runs["sedov3"], "sedov3", 4)[k] for k in ("r", "rho")))
    assert ac["half_max"] > R_SHOCK and ac["half_max"] > plain["half_max"]
    assert abs(ac["half_max"] / R_SHOCK - 1.0) < 0.15  # ahead, but still the same blast


def profile_errors(runs, name):
    r = np.linspace(1e-4, 0.5, 4001)
    rho, vr, p = sedov_exact.profile(r, 0.04, E=1.0, rho0=1.0, gamma=5 / 3, dim=3)
    ref = {"r": r, "rho": rho, "vr": vr, "P": p}
    return radial_errors(snapshot(runs[name], name, 4), ref, R_SHOCK, nbins=24)


@pytest.mark.parametrize("name", SLIDES)
def test_radial_profile_against_sedov_taylor(runs, name):
    err = profile_errors(runs, name)
    # binned L1 inside 1.2 r_s at 24^3.  The shell (peak rho 4) is thinner than h and
    # the few hot particles at the centre keep the entropy they were given, so plain
    # SPH is poor in P and v_r (the slides' "disaster").  Measured: rho 0.35/0.36/0.28,
    # P 1.89/2.03/0.89, v_r 0.52/0.59/0.57 (sedov/sedov2/sedov3); the bounds, ~1.4x
    # those, catch a broken scheme, not noise
    assert err["rho"] < 0.5
    assert err["P"] < 3.0
    assert err["vr"] < 0.8


def test_gsph_radial_profile(runs):
    """Godunov SPH: the Riemann solver gives the post-shock flow without a viscosity's
    noise, so v_r, the slides' "disaster", is much better than plain SPH's.  Measured
    at 24^3: rho 0.32, P 3.04, v_r 0.295 (plain 0.35, 1.89, 0.52); the interior
    pressure stays high, as in plain SPH (the few hot central particles).  The bounds
    are ~1.4x the measured values; v_r must beat plain SPH's by a third at least."""
    err = profile_errors(runs, "sedov_gsph")
    assert err["rho"] < 0.45 and err["P"] < 4.3 and err["vr"] < 0.42
    assert err["vr"] < 0.67 * profile_errors(runs, "sedov")["vr"]


def test_conduction_improves_pressure(runs):
    """The slides: with AC the pressure is better (and density less noisy)."""
    r = np.linspace(1e-4, 0.5, 4001)
    rho, vr, p = sedov_exact.profile(r, 0.04, E=1.0, rho0=1.0, gamma=5 / 3, dim=3)
    ref = {"r": r, "rho": rho, "vr": vr, "P": p}
    plain = radial_errors(snapshot(runs["sedov"], "sedov", 4), ref, R_SHOCK, nbins=24)
    ac = radial_errors(snapshot(runs["sedov3"], "sedov3", 4), ref, R_SHOCK, nbins=24)
    assert ac["P"] < 0.75 * plain["P"]  # measured 0.89 against 1.89


@pytest.mark.parametrize("name", list(BUILDS))
def test_conservation_and_positive_entropy(runs, name):
    params = sedov_params(name, Ngrid=NGRID)
    mass = 1.0 / NGRID ** 3
    energies = []
    for k in range(5):
        cols = snapshot(runs[name], name, k)
        v = np.column_stack([cols["vx"], cols["vy"], cols["vz"]])
        momentum = np.abs(np.sum(mass * v, axis=0))
        # pair forces cancel; what is left is round-off of sum m|v|
        assert np.all(momentum <= 1e-12 * np.sum(mass * np.abs(v), axis=0) + 1e-300)
        assert np.all(cols["A"] > 0) and np.all(np.isfinite(cols["A"]))
        energies.append(np.sum(mass * (0.5 * np.sum(v * v, axis=1) + cols["u"])))
    assert params["Gamma"] == pytest.approx(5 / 3)
    # 1e-3 is the acceptance; CourantFac 0.15 in the parameter files is what keeps the
    # explosive start within it (0.25 gives 2e-3 at Ngrid 32)
    assert np.max(np.abs(np.array(energies) / energies[0] - 1.0)) < 1e-3
