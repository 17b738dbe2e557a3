"""REDUCEVISC (Morris & Monaghan 1997) and AC (Price 2008) on the shock tube.

The three runs of the slides -- plain, REDUCEVISC, REDUCEVISC + AC -- each with its
own build, at Ngrid 400 to t = 0.1, compared with the exact Riemann solution.
"""
import os

import numpy as np
import pytest

from conftest import ONE_D_AC, PLAIN, SHOCK_AC, SHOCK_VISC, SHOCKTUBE, write_param
from sph import riemann
from sph.snapshot import read_snapshot

VISC = "-DONE_D_SHOCKTUBE -DREDUCEVISC -DOMP=2"
P_STAR = 0.357226  # Riemann star pressure (sph.riemann, DESIGN.md: 0.3572)


def contact_position(t=0.1):
    st = riemann.SHOCKTUBE
    return riemann.wave_positions(t, st["left"], st["right"], st["gamma"])["contact"]


def l1(cols, window=(-0.25, 0.25)):
    st = riemann.SHOCKTUBE
    rho, v, p = riemann.sample(cols["x"], 0.1, st["left"], st["right"], st["gamma"])
    m = (cols["x"] >= window[0]) & (cols["x"] <= window[1])
    return {name: np.mean(np.abs(cols[name][m] - ref[m]))
            for name, ref in (("rho", rho), ("v", v), ("P", p))}


def contact_blip(cols):
    """max |P - p*| / p* within 3 smoothing lengths of the exact contact."""
    xc = contact_position()
    h = cols["h"][np.argmin(np.abs(cols["x"] - xc))]
    near = np.abs(cols["x"] - xc) < 3.0 * h
    return np.max(np.abs(cols["P"][near] - P_STAR)) / P_STAR


def run_case(build, opt, folder, name, scene):
    os.makedirs(folder, exist_ok=True)
    write_param(folder, name + ".param", **dict(scene, OutputFileBase=name))
    result = build(opt).run(name + ".param", folder)
    assert result.returncode == 0, result.stderr
    return folder


@pytest.fixture(scope="module")
def runs(build, tmp_path_factory):
    base = tmp_path_factory.mktemp("options")
    cases = {
        "plain": (PLAIN, SHOCKTUBE),
        "visc": (VISC, SHOCK_VISC),
        "ac": (ONE_D_AC, SHOCK_AC),
    }
    out = {}
    for name, (opt, scene) in cases.items():
        folder = run_case(build, opt, str(base / name), name, scene)
        out[name] = {k: read_snapshot(os.path.join(folder, f"{name}_{k}.txt"))[1]
                     for k in range(11)}
        out[name]["folder"] = folder
    return out


def test_alpha_only_in_reducevisc_builds(build):
    assert "Alpha" not in build(PLAIN).module().particle_dtype().names
    assert "Alpha" in build(VISC).module().particle_dtype().names


def test_alpha_low_away_from_shock_and_raised_at_it(runs):
    cols = runs["visc"][10]
    shock = riemann.wave_positions(0.1, **{k: riemann.SHOCKTUBE[k] for k in
                                           ("left", "right", "gamma")})["right_shock"]
    alpha, x = cols["alpha"], cols["x"]
    # undisturbed left state (x < -0.2, ahead of the rarefaction head at -0.129):
    # alpha decays towards MinAlpha = 0.1 on tau = 2 h / c ~ 0.02 after the start
    assert np.all(alpha[(x < -0.2) & (x > -0.35)] < 0.15)
    # at the shock compression drives alpha up: at least three times MinAlpha
    assert alpha[np.abs(x - shock) < 0.02].max() > 0.3
    assert np.all((alpha >= 0.1) & (alpha <= 1.0))  # clamped to [MinAlpha, ArtBulkViscConst]


def test_reducevisc_keeps_density_and_pressure_errors(runs):
    plain, visc = l1(runs["plain"][10]), l1(runs["visc"][10])
    # the acceptance: within 10% of the plain run (less viscosity should not
    # smear the shock more; the velocity is allowed to ring more and is not bounded here)
    assert visc["rho"] <= 1.10 * plain["rho"]
    assert visc["P"] <= 1.10 * plain["P"]


def test_conduction_flattens_pressure_at_contact(runs):
    plain, ac = runs["plain"][10], runs["ac"][10]
    # the slides' point: conduction removes the pressure blip at the contact (acceptance: 2x)
    assert contact_blip(ac) <= 0.5 * contact_blip(plain)
    assert l1(ac)["P"] < l1(plain)["P"]


@pytest.mark.parametrize("case", ["visc", "ac"])
def test_conservation_with_options(runs, case):
    m = 1.0 / SHOCKTUBE["Ngrid"]  # equal masses, rho_L / Ngrid
    gamma = SHOCKTUBE["Gamma"]
    energies = []
    for k in range(11):
        cols = runs[case][k]
        # total momentum starts at 0; pair forces cancel to round-off of sum m|v|
        assert abs(np.sum(m * cols["v"])) < 1e-13 * np.sum(m * np.abs(cols["v"])) + 1e-300
        energies.append(np.sum(m * (0.5 * cols["v"] ** 2 + cols["u"])))
    # the leapfrog conserves energy to its truncation error; 1e-3 is the acceptance
    assert np.max(np.abs(np.array(energies) / energies[0] - 1.0)) < 1e-3


def test_strong_conduction_never_writes_negative_entropy(build, tmp_path):
    folder = str(tmp_path)
    write_param(folder, "stress.param", **dict(SHOCK_AC, OutputFileBase="stress",
                                                ArtBulkCondConst=10.0))
    result = build(ONE_D_AC).run("stress.param", folder)
    written = sorted(f for f in os.listdir(folder) if f.startswith("stress_")
                     and f[7:-4].isdigit())
    for name in written:
        cols = read_snapshot(os.path.join(folder, name))[1]
        assert np.all(np.isfinite(cols["A"])) and np.all(cols["A"] > 0)
        assert np.all(np.isfinite(cols["P"])) and np.all(cols["P"] > 0)
    # it either completes or stops with a message naming the check that failed
    if result.returncode != 0:
        assert "entropy" in result.stderr or "NaN" in result.stderr, result.stderr
    else:
        assert "stress_10.txt" in written
