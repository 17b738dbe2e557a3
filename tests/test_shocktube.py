"""The 1-D shock tube of the slides, end to end: accuracy against the exact Riemann
solution, convergence, outputs, conservation, the periodic box,
the free ends, and the literal course workflow (make; cd shocktube; python ../sph).
"""
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import PLAIN, ROOT, SHOCKTUBE, write_param
from sph import riemann
from sph.snapshot import read_header, read_snapshot

PERIODIC = "-DONE_D_SHOCKTUBE -DPERIODIC=1.0 -DOMP=2"
T_END = 0.1
GAMMA = 5.0 / 3.0
LEFT, RIGHT = riemann.SHOCKTUBE["left"], riemann.SHOCKTUBE["right"]  # (rho, v, P)
C_LEFT = math.sqrt(GAMMA * LEFT[2] / LEFT[0])     # 1.291
C_RIGHT = math.sqrt(GAMMA * RIGHT[2] / RIGHT[0])  # 0.816

# The issue's acceptance thresholds for the slides' parameters at Ngrid 400, a little
# above what the reference prototype measured (8.8e-3, 1.34e-2, 1.13e-2).
LIMITS_SLIDES = dict(rho=9.5e-3, v=1.45e-2, P=1.2e-2)
# With SWIFT's settings (ArtBulkViscConst 0.8, Nngb 4.28): less viscosity, narrower
# kernel, sharper discontinuities.
LIMITS_SWIFT = dict(rho=7e-3, v=1.2e-2, P=9e-3)


def run_tube(build_, folder, threads=None, **changes):
    os.makedirs(folder, exist_ok=True)
    write_param(str(folder), "shocktube.param", **dict(SHOCKTUBE, **changes))
    result = build_.run("shocktube.param", str(folder), threads=threads)
    assert result.returncode == 0, result.stderr
    return result


def snapshot(folder, k=10):
    return read_snapshot(os.path.join(str(folder), f"shocktube_{k}.txt"))


def l1(cols, window=(-0.25, 0.25)):
    """L1 errors over window[0] <= x <= window[1] against the exact solution."""
    rho, v, pres = riemann.sample(cols["x"], T_END, LEFT, RIGHT, GAMMA)
    inside = (cols["x"] >= window[0]) & (cols["x"] <= window[1])
    exact = dict(rho=rho, v=v, P=pres)
    return {c: float(np.mean(np.abs(cols[c][inside] - exact[c][inside]))) for c in exact}


@pytest.fixture(scope="module")
def plain(build, tmp_path_factory):
    folder = tmp_path_factory.mktemp("plain_1thread")
    result = run_tube(build(PLAIN), folder, threads=1)
    assert "1 thread(s)" in result.stdout
    return folder


@pytest.fixture(scope="module")
def periodic(build, tmp_path_factory):
    folder = tmp_path_factory.mktemp("periodic")
    run_tube(build(PERIODIC), folder)
    return folder


def test_accuracy_slides_parameters(plain):
    errors = l1(snapshot(plain)[1])
    print("L1 slides, Ngrid 400:", errors)
    for column, limit in LIMITS_SLIDES.items():
        assert errors[column] <= limit, (column, errors)


def test_accuracy_swift_settings(build, tmp_path):
    run_tube(build(PLAIN), tmp_path, ArtBulkViscConst=0.8, Nngb=4.28)
    errors = l1(snapshot(tmp_path)[1])
    print("L1 SWIFT settings, Ngrid 400:", errors)
    for column, limit in LIMITS_SWIFT.items():
        assert errors[column] <= limit, (column, errors)


def test_convergence(build, tmp_path, plain):
    errors = {}
    for ngrid in (200, 800):
        run_tube(build(PLAIN), tmp_path / str(ngrid), Ngrid=ngrid)
        errors[ngrid] = l1(snapshot(tmp_path / str(ngrid))[1])["rho"]
    errors[400] = l1(snapshot(plain)[1])["rho"]
    orders = [math.log2(errors[n] / errors[2 * n]) for n in (200, 400)]
    print("L1(rho) by Ngrid:", errors, "observed orders:", orders)
    assert errors[200] > errors[400] > errors[800]
    # Shock-capturing SPH is at best first order where the solution is discontinuous
    # (the shock and contact are spread over a few h ~ 1/Ngrid, and L1 is dominated by
    # them); 0.5 allows for the slower convergence of the contact's blip and the
    # rarefaction's corners while still failing a scheme that does not converge.
    assert min(orders) > 0.5, orders


def test_snapshots_and_times(plain):
    for k in range(11):
        header, cols = snapshot(plain, k)
        # BegTime + k DtOutput in double: at most an ulp from 0.01 k
        assert abs(float(header["time"]) - 0.01 * k) <= 1e-15, header["time"]
        assert header["columns"].split()[:5] == ["x", "v", "rho", "u", "P"]
        assert len(cols["x"]) == 250  # 200 left + 50 right particles, none lost
        assert "ONE_D_SHOCKTUBE" in header["options"].split()
    assert not os.path.exists(os.path.join(str(plain), "shocktube_11.txt"))
    assert not [f for f in os.listdir(str(plain)) if f.startswith(".tmp_")]


def conservation_log(folder):
    path = os.path.join(str(folder), "shocktube_conservation.txt")
    header = read_header(path)
    assert header["columns"].split() == ["time", "step", "mass", "px", "energy",
                                         "rel_energy_change"]
    return np.loadtxt(path, ndmin=2)


@pytest.mark.parametrize("which", ["plain", "periodic"])
def test_conservation(which, request):
    folder = request.getfixturevalue(which)
    log = conservation_log(folder)
    assert len(log) == 11
    mass = 1.0 / SHOCKTUBE["Ngrid"]
    momenta, energies = [], []
    for k in range(11):
        header, cols = snapshot(folder, k)
        assert abs(log[k, 0] - 0.01 * k) <= 1e-12  # the log is printed to 11 digits
        assert log[k, 1] == int(header["step"])
        n = len(cols["x"])
        assert n == 250
        # mass: the same particles with the same masses, printed to 11 digits
        assert log[k, 2] == log[0, 2] and abs(log[k, 2] - n * mass) <= 1e-10 * n * mass
        p = np.sum(mass * cols["v"])
        p_abs = np.sum(mass * np.abs(cols["v"]))
        energy = np.sum(mass * (0.5 * cols["v"] ** 2 + cols["u"]))
        momenta.append((p, p_abs, log[k, 3]))
        energies.append(energy)
        # the log and the snapshot agree on E to the log's 11 printed digits
        assert abs(log[k, 4] - energy) <= 1e-9 * energy
    p0 = momenta[0][0]
    assert p0 == 0.0 and momenta[0][2] == 0.0  # everything starts at rest
    for k, (p, p_abs, p_log) in enumerate(momenta[1:], start=1):
        # pairwise antisymmetric forces: total momentum changes by round-off only,
        # ~1e-16 of sum m|v| per step (snapshots print doubles exactly)
        assert abs(p - p0) <= 1e-13 * p_abs, (k, p, p_abs)
        assert abs(p_log - p0) <= 1e-13 * p_abs, (k, p_log, p_abs)
    drift = np.array(energies) / energies[0] - 1.0
    print(which, "max |E/E0 - 1| from snapshots:", np.max(np.abs(drift)),
          "from the log:", np.max(np.abs(log[:, 5])),
          "max |p|/sum m|v|:", max(abs(p) / pa for p, pa, _ in momenta[1:]),
          "log:", max(abs(pl) / pa for _, pa, pl in momenta[1:]))
    # entropy formulation + KDK conserve energy to the time-integration error (and
    # the 1e-10 h tolerance), not exactly: 1e-3 of E is the limit asked for
    assert np.max(np.abs(drift)) <= 1e-3
    assert np.max(np.abs(log[:, 5])) <= 1e-3
    assert np.allclose(log[:, 5], drift, rtol=0, atol=1e-9)  # the same numbers


def test_periodic_box_same_interior(periodic):
    header, cols = snapshot(periodic)
    assert "PERIODIC=1.0" in header["options"].split()
    assert np.all(cols["x"] >= -0.5) and np.all(cols["x"] < 0.5)  # wrapped into the box
    errors = l1(cols)
    print("L1 periodic, Ngrid 400:", errors)
    for column, limit in LIMITS_SLIDES.items():
        assert errors[column] <= limit, (column, errors)


@pytest.mark.parametrize("which", ["plain", "periodic"])
def test_ends_do_not_reach_the_interior(which, request):
    """DESIGN.md: nothing from the ends may reach |x| < 0.3 by t = 0.1. Free ends send
    a rarefaction (and an SPH compression pulse, below) inwards; the periodic box has a
    second Riemann problem at x = +-0.5 whose shock reaches x = 0.357."""
    folder = request.getfixturevalue(which)
    _, start = snapshot(folder, 0)
    _, end = snapshot(folder, 10)
    band = (np.abs(end["x"]) >= 0.25) & (np.abs(end["x"]) < 0.3)
    assert band.sum() >= 20
    for column in ("rho", "P"):
        change = np.abs(end[column][band] / start[column][band] - 1.0)
        print(which, column, "max relative change for 0.25 <= |x| < 0.3:", change.max())
        # the interior waves' smooth precursors leave ~1e-4 here (measured 1.1e-4 rho,
        # 1.8e-4 P); anything from the ends arriving would be >= 1e-2 (its profiles
        # are steep: percent level within one h of their fronts)
        assert change.max() <= 1e-3, (which, column)
    assert np.max(np.abs(end["v"][band])) <= 1e-3 * C_RIGHT  # the same, in v / c


def test_free_ends_rarefy_no_faster_than_sound(plain):
    """Free ends: the exact solution has the vacuum rarefactions' heads at x = -0.5 +
    c_L t = -0.371 and 0.5 - c_R t = 0.418, nothing ahead of them.

    Measured: ahead of the heads the gas is not rarefied (relative change >= -2.2e-4),
    but SPH sends a compression pulse in front of each rarefaction (+3.1% rho at
    x = -0.356, +3.8% at x = 0.384, moving with the characteristic speed c + v): at
    t = 0 the end particle has only half a kernel of neighbours (rho = 0.68) at the
    nominal u, so its P/rho^2 is ~1.5 times the interior's and it pushes its
    neighbours inwards. The pulse is an artefact of SPH free surfaces; it stays
    outside |x| < 0.3 (test above) and is bounded here so that a real change of the
    boundary (a reflecting or periodic end gives O(1)) fails."""
    _, start = snapshot(plain, 0)
    _, end = snapshot(plain, 10)
    m = 1.0 / SHOCKTUBE["Ngrid"]
    h_left = SHOCKTUBE["Nngb"] * m / (2.0 * LEFT[0])    # 0.00625
    h_right = SHOCKTUBE["Nngb"] * m / (2.0 * RIGHT[0])  # 0.025
    x = end["x"]
    # a particle senses the rarefaction once it is within one kernel radius h of it
    ahead_left = (x > -0.5 + C_LEFT * T_END + h_left) & (x < -0.3)
    ahead_right = (x > 0.3) & (x < 0.5 - C_RIGHT * T_END - h_right)
    for name, ahead in (("left", ahead_left), ("right", ahead_right)):
        assert ahead.sum() >= 5, name
        drho = end["rho"][ahead] / start["rho"][ahead] - 1.0
        dp = end["P"][ahead] / start["P"][ahead] - 1.0
        print(name, "end region rho change in [%.2e, %.2e], P change in [%.2e, %.2e]"
              % (drho.min(), drho.max(), dp.min(), dp.max()))
        # not rarefied: 1e-3 is 5x the measured -2.2e-4 and a tenth of the -1e-2 the
        # rarefaction gives one h behind its head
        assert drho.min() >= -1e-3, name
        assert dp.min() >= (1 - 1e-3) ** GAMMA - 1, name  # P of an isentropic 1e-3
        # the compression pulse (measured 3.8% rho, 6.4% P): bounded by 5% in rho
        assert drho.max() <= 5e-2, name
        assert dp.max() <= (1 + 5e-2) ** GAMMA - 1, name  # the pulse is isentropic


def test_slides_workflow(tmp_path, plain):
    """Edit the Makefile's OPT lines, `make`, `cd shocktube`, `python ../sph
    shocktube.param`: in a copy of the repository, with nothing from the test builds."""
    copy = tmp_path / "sph-course"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(
        ".git", ".builds", "build", "*.so", "__pycache__", "*.egg-info", ".pytest_cache",
        ".benchmarks", "shocktube_*.txt", "shock_*_*.txt", "*_conservation.txt",
        "kh_*.txt", "sedov_*.txt", "*.png", ".tmp_*"))
    makefile = (copy / "Makefile").read_text()
    # the course's edit: here the thread count, keeping the default ONE_D_SHOCKTUBE
    assert makefile.count("\nOPT += -DOMP=2\n") == 1
    assert "\nOPT += -DONE_D_SHOCKTUBE\n" in makefile
    (copy / "Makefile").write_text(makefile.replace("\nOPT += -DOMP=2\n",
                                                    "\nOPT += -DOMP=1\n"))
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPT", "SYSTYPE", "PYTHONPATH", "OMP_NUM_THREADS", "MAKEFLAGS")}
    make = subprocess.run(["make", "build"], cwd=copy, env=dict(env, PYTHON=sys.executable),
                          capture_output=True, text=True, timeout=600)
    assert make.returncode == 0, make.stdout + make.stderr
    run = subprocess.run([sys.executable, "../sph", "shocktube.param"],
                         cwd=copy / "shocktube", env=env, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr
    assert "1 thread(s)" in run.stdout  # -DOMP=1 from the edited Makefile
    out = copy / "shocktube" / "shocktube_10.txt"
    header = read_header(str(out))
    assert {"ONE_D_SHOCKTUBE", "OMP=1"} <= set(header["options"].split())
    assert float(header["time"]) == pytest.approx(0.1, abs=1e-15)
    # the same core as the test build: the numbers are identical, only the options
    # header line differs (OMP=1 instead of OMP=2)
    mine = [line for line in out.read_text().splitlines() if not line.startswith("#")]
    with open(os.path.join(str(plain), "shocktube_10.txt")) as f:
        theirs = [line for line in f.read().splitlines() if not line.startswith("#")]
    assert mine == theirs
