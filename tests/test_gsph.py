"""Godunov SPH (-DGSPH; Inutsuka 2002, csrc/gsph.h and csrc/riemann.h).

1. The pair Riemann solver of the C core against sph.riemann (the independent Python
   reference) on Toro's five tests and on random pairs, its mirror symmetry, vacuum.
2. The build: GSPH does not combine with REDUCEVISC or AC (buildopts, setup.py); the
   reader refuses ArtBulkViscConst in a GSPH build.
3. The shock tube of shocktube/shock_gsph.param against the exact solution and the
   issue's anchor, PySPH's GSPH scheme on the same tube (L1 rho 7.4e-3, v 1.25e-2,
   P 9.0e-3, contact blip 0.0085, order 0.95); conservation; the stress cases.

Thread bit-identity, restarts and the Sedov rows are in test_threads.py,
test_restart.py and test_sedov.py with the other builds'.
"""
import glob
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import (ROOT, assert_clean, assert_one_error_line, scene_params,
                      write_param)
from sph import riemann
from sph.buildopts import OptError, parse_opt
from sph.compare import l1_1d
from sph.params import ParamError, read_params
from sph.snapshot import read_header, read_snapshot

GSPH_1D = "-DONE_D_SHOCKTUBE -DGSPH -DOMP=2"
SHOCK_GSPH = scene_params("shocktube/shock_gsph.param", "GSPH")
TUBE = riemann.SHOCKTUBE

# Toro (2nd ed.), table 4.1: left state, right state (rho, u, p), gamma 1.4
TORO = {
    1: ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1)),
    2: ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4)),
    3: ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01)),
    4: ((1.0, 0.0, 0.01), (1.0, 0.0, 100.0)),
    5: ((5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950)),
}


@pytest.fixture(scope="module")
def core(build):
    return build(GSPH_1D).module()


def sound(state, gamma):
    return math.sqrt(gamma * state[2] / state[0])


# ------------------------------------------------------------- 1. the pair solver

@pytest.mark.parametrize("test", list(TORO))
def test_pair_solver_matches_the_reference_on_toros_tests(core, test):
    """Newton stops after a step below 1e-6 of p, so what is left is ~1e-12 of p*
    (riemann.h); 1e-10 leaves room for the rounding of 460/46-bar states (test 5)."""
    left, right = TORO[test]
    p, u = core.riemann(left, right, 1.4)
    p_ref, u_ref = riemann.star_state(left, right, 1.4)
    assert p == pytest.approx(p_ref, rel=1e-10)
    scale = abs(left[1]) + abs(right[1]) + sound(left, 1.4) + sound(right, 1.4)
    assert abs(u - u_ref) <= 1e-10 * scale


def test_pair_solver_on_random_pairs(core):
    """Pairs like those of a run: jumps of density and pressure up to 1e3 and
    approaching or separating velocities up to twice the sound speeds (vacuum
    excluded), gamma 5/3 and 1.4: every guess branch and both wave kinds."""
    rng = np.random.default_rng(16)
    worst_p = worst_u = 0.0
    for _ in range(500):
        gamma = rng.choice([5 / 3, 1.4])
        left = (10 ** rng.uniform(-1.5, 1.5), 0.0, 10 ** rng.uniform(-1.5, 1.5))
        right = (10 ** rng.uniform(-1.5, 1.5), 0.0, 10 ** rng.uniform(-1.5, 1.5))
        c = sound(left, gamma) + sound(right, gamma)
        du = rng.uniform(-2.0, 0.9 * 2 / (gamma - 1)) * c * 0.5
        left, right = (left[0], -0.5 * du, left[2]), (right[0], 0.5 * du, right[2])
        p, u = core.riemann(left, right, gamma)
        p_ref, u_ref = riemann.star_state(left, right, gamma)
        worst_p = max(worst_p, abs(p / p_ref - 1.0))
        worst_u = max(worst_u, abs(u - u_ref) / c)
    assert worst_p < 1e-10 and worst_u < 1e-10, (worst_p, worst_u)


@pytest.mark.parametrize("test", list(TORO))
def test_pair_solver_is_mirror_symmetric(core, test):
    """The same problem seen from the other particle (L <-> R, u -> -u) gives the same
    p* and the opposite u*, bit for bit: what makes the pair forces cancel exactly."""
    (rl, ul, pl), (rr, ur, pr) = TORO[test]
    p, u = core.riemann((rl, ul, pl), (rr, ur, pr), 1.4)
    p_m, u_m = core.riemann((rr, -ur, pr), (rl, -ul, pl), 1.4)
    assert p_m == p and u_m == -u


def test_pair_solver_vacuum(core):
    """States that open a vacuum (u_R - u_L >= 2(c_L + c_R)/(gamma - 1), Toro 4.40) do
    not push: p* = 0, where sph.riemann refuses them."""
    left, right = (1.0, -5.0, 0.4), (1.0, 5.0, 0.4)
    with pytest.raises(ValueError):
        riemann.star_state(left, right, 1.4)
    assert core.riemann(left, right, 1.4) == (0.0, 0.0)



@pytest.mark.parametrize("p", [1e-6, 1.0033893e-06, 2.5])
@pytest.mark.parametrize("ulps", [1, 2, 3])
def test_pair_solver_on_states_a_round_off_apart(core, p, ulps):
    """Two gases at rest whose pressures differ by a few ulp (the ambient gas ahead of
    the Sedov blast, half the pairs at 32^3): p* lies between them.  A Newton step
    below half an ulp once failed the bracket test and set off a bisection that
    stopped 1e-6 away from p*."""
    p_r = p
    for _ in range(ulps):
        p_r = math.nextafter(p_r, math.inf)
    for left, right in (((1.0, 0.0, p), (1.0, 0.0, p_r)), ((1.0, 0.0, p_r), (1.0, 0.0, p))):
        p_star, u_star = core.riemann(left, right, 5.0 / 3.0)
        assert p <= p_star <= p_r, (left, right, p_star)
        assert abs(u_star) < 1e-12 * math.sqrt(p)

# ------------------------------------------------------------------- 2. the build

@pytest.mark.parametrize("others", [["REDUCEVISC"], ["AC"], ["REDUCEVISC", "AC"]])
def test_gsph_does_not_combine_with_viscosity_options(others):
    opt = "-DONE_D_SHOCKTUBE -DGSPH " + " ".join("-D" + o for o in others)
    with pytest.raises(OptError) as info:
        parse_opt(opt)
    message = str(info.value)
    assert "-DGSPH" in message and "artificial viscosity" in message
    for other in others:
        assert f"-D{other}" in message and f"'OPT += -D{other}'" in message


def test_setup_stops_on_the_conflict(tmp_path):
    """`make` (setup.py) stops before compiling, one line naming both flags."""
    env = dict(os.environ, OPT="-DTWO_D_KH -DGSPH -DAC", SYSTYPE="with_omp")
    result = subprocess.run(
        [sys.executable, "setup.py", "build_ext", "--build-lib", str(tmp_path / "lib"),
         "--build-temp", str(tmp_path / "tmp")],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("sph build: ") and "-DGSPH" in last and "-DAC" in last, last
    assert not glob.glob(str(tmp_path / "**" / "*.o"), recursive=True)


def test_module_reports_gsph(core):
    assert "GSPH" in core.OPTIONS.split()
    assert "Alpha" not in core.particle_dtype().names


def test_reader_refuses_artificial_viscosity_in_a_gsph_build():
    path = os.path.join(ROOT, "shocktube", "shocktube.param")
    with pytest.raises(ParamError) as info:
        read_params(path, {"ONE_D_SHOCKTUBE", "GSPH"})
    message = str(info.value)
    assert path in message and "line 4" in message and "ArtBulkViscConst" in message
    assert "-DGSPH" in message and "remove the line" in message


@pytest.mark.parametrize("path,scene", [
    ("shocktube/shock_gsph.param", "ONE_D_SHOCKTUBE"), ("kh/kh_gsph.param", "TWO_D_KH"),
    ("sedov/sedov_gsph.param", "THREE_D_SEDOV")])
def test_gsph_parameter_files(path, scene):
    """Each names its build in its first line (DESIGN.md), reads on that build, and is
    refused by the plain build it would otherwise run on (no ArtBulkViscConst)."""
    full = os.path.join(ROOT, path)
    with open(full) as f:
        assert f.readline().strip() == f"% build: OPT += -D{scene} -DGSPH"
    params = read_params(full, {scene, "GSPH"})
    assert "ArtBulkViscConst" not in params
    with pytest.raises(ParamError, match="ArtBulkViscConst' is missing"):
        read_params(full, {scene})


@pytest.mark.parametrize("name", ["kh_gsph", "kh_mcnally_gsph"])
def test_gsph_wendland_files_change_the_kernel_alone(name):
    """kh/<name>_wendland.param is <name>.param with the Wendland C4 kernel and 50
    neighbours, nothing else: docs/validation.md compares the two for the kernel's
    effect on the mode (the cubic spline's interface stays pinned at a particle
    spacing), so any other difference would spoil that comparison."""
    full = os.path.join(ROOT, "kh", name + "_wendland.param")
    with open(full) as f:
        assert f.readline().startswith("% build: OPT += -DTWO_D_KH -DGSPH -DWENDLAND_C4 ")
    options = {"TWO_D_KH", "GSPH"}
    base = read_params(os.path.join(ROOT, "kh", name + ".param"), options)
    wendland = read_params(full, options | {"WENDLAND_C4"})
    changed = {k for k in set(base) | set(wendland) if base.get(k) != wendland.get(k)}
    assert changed == {"Nngb", "OutputFileBase"}
    assert wendland["Nngb"] == 50 and wendland["OutputFileBase"] == name + "_wendland"


def test_slides_file_on_a_gsph_build_is_one_clear_line(build, tmp_path):
    write_param(str(tmp_path), "shocktube.param", **scene_params("shocktube/shocktube.param"))
    result = build(GSPH_1D).run("shocktube.param", str(tmp_path))
    assert_one_error_line(result, 2, "shocktube.param", "ArtBulkViscConst", "-DGSPH")
    assert os.listdir(str(tmp_path)) == ["shocktube.param"]


# -------------------------------------------------------------- 3. the shock tube

def tube_run(build, folder, **changes):
    os.makedirs(folder, exist_ok=True)
    write_param(folder, "shock_gsph.param", **dict(SHOCK_GSPH, **changes))
    result = build(GSPH_1D).run("shock_gsph.param", folder)
    assert_clean(result)
    return result


@pytest.fixture(scope="module")
def tubes(build, tmp_path_factory):
    """shock_gsph.param at Ngrid 400 (the file's) and 1600, to t = 0.1."""
    out = {}
    for ngrid in (400, 1600):
        folder = str(tmp_path_factory.mktemp(f"gsph{ngrid}"))
        result = tube_run(build, folder, Ngrid=ngrid)
        assert result.returncode == 0, result.stderr
        out[ngrid] = folder
    return out


def tube_l1(cols):
    x = np.linspace(-0.5, 0.5, 20001)
    rho, v, p = riemann.sample(x, 0.1, TUBE["left"], TUBE["right"], TUBE["gamma"])
    return l1_1d(cols, {"x": x, "rho": rho, "v": v, "P": p})


def contact_blip(cols):
    """max |P - p*| / p* within +-0.036 of the exact contact (the anchor's measure)."""
    p_star, _ = riemann.star_state(TUBE["left"], TUBE["right"], TUBE["gamma"])
    xc = riemann.wave_positions(0.1, TUBE["left"], TUBE["right"], TUBE["gamma"])["contact"]
    near = np.abs(cols["x"] - xc) <= 0.036
    return np.max(np.abs(cols["P"][near] - p_star)) / p_star


def final(folder):
    return read_snapshot(os.path.join(folder, "shock_gsph_10.txt"))[1]


def test_no_worse_than_pysphs_gsph(tubes):
    """The issue's target at Ngrid 400: each L1 over |x| <= 0.25 no worse than PySPH's
    GSPH (7.4e-3, 1.25e-2, 9.0e-3), the contact blip <= 0.01 (PySPH: 0.0085).
    Measured: 5.60e-3, 9.08e-3, 6.32e-3 and 0.0092; plain SPH (shocktube.param) has
    8.75e-3, 1.34e-2, 1.13e-2 and 0.18."""
    cols = final(tubes[400])
    err = tube_l1(cols)
    assert err["rho"] <= 7.4e-3 and err["v"] <= 1.25e-2 and err["P"] <= 9.0e-3, err
    assert contact_blip(cols) <= 0.01


def test_converges_at_first_order(tubes):
    """The anchor converges at order 0.95 in rho; measured here 1.01 from Ngrid 400 to
    1600 (5.60e-3 -> 1.38e-3), and the blip shrinks (0.0045 at 1600)."""
    low, high = (tube_l1(final(tubes[n]))["rho"] for n in (400, 1600))
    assert math.log(low / high) / math.log(4.0) >= 0.95
    assert contact_blip(final(tubes[1600])) <= 0.01


def test_conservation(tubes):
    """Momentum: the pair forces cancel exactly (the same p* from both sides), what is
    left is the round-off of the sums.  Energy: the leapfrog's truncation error,
    measured +1.5e-5 at t = 0.1; 1e-4 catches a thermal equation that does not match
    the force (converting du/dt to dA/dt without the grad-h factor drifts by 2.5e-3)."""
    m = 1.0 / SHOCK_GSPH["Ngrid"]
    energies = []
    for k in range(11):
        cols = read_snapshot(os.path.join(tubes[400], f"shock_gsph_{k}.txt"))[1]
        assert abs(np.sum(m * cols["v"])) <= 1e-14 * np.sum(m * np.abs(cols["v"])) + 1e-300
        energies.append(np.sum(m * (0.5 * cols["v"] ** 2 + cols["u"])))
    assert np.max(np.abs(np.array(energies) / energies[0] - 1.0)) < 1e-4


def test_snapshots_keep_their_columns(tubes):
    header, cols = read_snapshot(os.path.join(tubes[400], "shock_gsph_10.txt"))
    assert header["columns"].split() == ["x", "v", "rho", "u", "P", "h", "A"]
    assert "GSPH" in header["options"].split()
    gamma = SHOCK_GSPH["Gamma"]
    assert np.allclose(cols["P"], cols["A"] * cols["rho"] ** gamma, rtol=1e-14)
    assert np.allclose(cols["u"], cols["P"] / ((gamma - 1) * cols["rho"]), rtol=1e-14)


def physical_snapshots(folder):
    """The number of regular snapshots in folder, each checked physical."""
    paths = [p for p in glob.glob(os.path.join(folder, "shock_gsph_*.txt"))
             if p[:-4].rsplit("_", 1)[1].isdigit()]
    for path in paths:
        cols = read_snapshot(path)[1]
        for name, values in cols.items():
            assert np.all(np.isfinite(values)), (path, name)
        for name in ("rho", "u", "P", "h", "A"):
            assert np.all(cols[name] > 0), (path, name)
    return len(paths)


def test_pressure_ratio_1e5(build, tmp_path):
    """RightPressure 1e-5: completes, physical, the shock where it belongs (measured
    0.1199, exact 0.1196; plain SPH 0.1207)."""
    folder = str(tmp_path)
    result = tube_run(build, folder, RightPressure=1e-5)
    assert result.returncode == 0, result.stderr
    assert physical_snapshots(folder) == 11
    cols = final(folder)
    left, right = TUBE["left"], (0.25, 0.0, 1e-5)
    shock = riemann.wave_positions(0.1, left, right, TUBE["gamma"])["right_shock"]
    p_star, _ = riemann.star_state(left, right, TUBE["gamma"])
    rho_shocked = riemann._star_density(right, p_star, TUBE["gamma"])
    front = cols["x"][(cols["x"] > 0) & (cols["rho"] > 0.5 * (rho_shocked + 0.25))].max()
    assert abs(front - shock) < 0.005  # two particle spacings of the shocked gas


@pytest.mark.parametrize("changes,completes,phrases", [
    # four times the file's step: every field stays finite and positive, but the energy
    # grows (+1.96 by t = 0.1 when it was let run): the run stops once it is off by half
    (dict(CourantFac=1.0), False, ["total energy has changed", "lower CourantFac"]),
    (dict(CourantFac=2.0), False, ["check 'entropy > 0' failed", "lower CourantFac"]),
    # one particle in the right half: its entropy drains (gsph.h), the step shrinks;
    # the message's advice whole, to its last words
    (dict(RightDensity=1e-3, RightPressure=1e-4, Ngrid=2000), False,
     ["time step collapsed", "near vacuum", "add particles there or use a periodic box"]),
    (dict(Gamma=1666), False, ["failed at step 0", "check Gamma"]),
], ids=["courant-1", "courant-2", "near-vacuum", "gamma-1666"])
def test_stress_cases(build, tmp_path, changes, completes, phrases):
    """The README's stress matrix on a GSPH build: each completes physically or stops
    with the message naming the cause and a crash file; no regular snapshot holds a
    NaN or a non-positive rho, u, P, h or A."""
    folder = str(tmp_path)
    result = tube_run(build, folder, **changes)
    text = result.stdout + result.stderr
    assert result.returncode == (0 if completes else 1), text
    for phrase in phrases:
        assert phrase in text, text
    assert os.path.exists(os.path.join(folder, "shock_gsph_crash.txt")) != completes
    if not completes:
        assert "crash" in read_header(os.path.join(folder, "shock_gsph_crash.txt"))
    # a stop at step 0 writes no regular snapshot, any later stop at least the first
    assert physical_snapshots(folder) >= (0 if changes.get("Gamma") else 1)
