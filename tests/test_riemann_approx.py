"""-DGSPH_ANRS: Godunov SPH with Toro's adaptive non-iterative pair solver
(csrc/riemann.h, riemann_adaptive) instead of the exact iterative one.

1. The solver against sph.riemann (the independent exact reference) on Toro's five
   tests and on pairs like a run's, its mirror symmetry bit for bit, positivity, vacuum.
2. The build: -DGSPH_ANRS needs -DGSPH; its parameter files.
3. The shock tube of shocktube/shock_gsph_anrs.param: conservation, and its L1 errors
   and contact blip within 5% of the exact solver's (shock_gsph.param).
"""
import math
import os

import numpy as np
import pytest

from conftest import ROOT, assert_clean, scene_params, write_param
from sph import riemann
from sph.buildopts import OptError, parse_opt
from sph.params import read_params
from sph.snapshot import read_snapshot
from test_gsph import TORO, contact_blip, sound, tube_l1

ANRS_1D = "-DONE_D_SHOCKTUBE -DGSPH -DGSPH_ANRS -DOMP=2"
SHOCK_ANRS = scene_params("shocktube/shock_gsph_anrs.param", "GSPH GSPH_ANRS")
# the exact solver's tube at Ngrid 400 (shock_gsph.param, tests/test_gsph.py)
EXACT_TUBE = {"rho": 5.60e-3, "v": 9.08e-3, "P": 6.32e-3, "blip": 0.0092}

# How far the non-iterative solver may be from the exact one on Toro's tests, relative
# p* and u* in units of |u_L| + |u_R| + c_L + c_R, with the branch each takes and why.
TORO_TOLERANCE = {
    # rarefaction + shock, pressures 10 apart: the two-shock estimate, its weights g_K
    # taken at the PVRS pressure; measured p* +4.0%, u* -8.4% (its f_K are linearised
    # about p*, and the left wave is a rarefaction)
    1: (0.05, 0.10),
    # two rarefactions: the two-rarefaction solution is exact (measured 4e-16)
    2: (1e-12, 1e-12),
    # pressures 1e5 apart (a strong shock and rarefaction), the two-shock estimate:
    # measured p* +0.70%, u* -/+1.7%
    3: (0.01, 0.02),
    4: (0.01, 0.02),
    # two strong shocks colliding: the weights at the PVRS pressure (781, against p*
    # 1692) are too large, p* measured 26.6% low, u* +2.5%
    5: (0.30, 0.03),
}


@pytest.fixture(scope="module")
def core(build):
    return build(ANRS_1D).module()


def star_errors(core, left, right, gamma):
    """(relative p* error, u* error in units of the pair's speeds) against sph.riemann."""
    p, u = core.riemann(left, right, gamma)
    p_ref, u_ref = riemann.star_state(left, right, gamma)
    scale = abs(left[1]) + abs(right[1]) + sound(left, gamma) + sound(right, gamma)
    return abs(p / p_ref - 1.0), abs(u - u_ref) / scale


def mirror(left, right):
    return (right[0], -right[1], right[2]), (left[0], -left[1], left[2])


def random_pair(rng, spread, du_range):
    """Densities and pressures up to e^spread apart, approaching or separating at
    du_range (times c_L + c_R), in the pair's frame; gamma 5/3 or 1.4."""
    gamma = rng.choice([5 / 3, 1.4])
    left = (math.exp(rng.uniform(-spread, spread)), 0.0, math.exp(rng.uniform(-spread, spread)))
    right = (math.exp(rng.uniform(-spread, spread)), 0.0, math.exp(rng.uniform(-spread, spread)))
    du = rng.uniform(*du_range) * (sound(left, gamma) + sound(right, gamma))
    return (left[0], -0.5 * du, left[2]), (right[0], 0.5 * du, right[2]), gamma


# ------------------------------------------------------------- 1. the pair solver

@pytest.mark.parametrize("test", list(TORO))
def test_toros_tests_within_the_stated_tolerance(core, test):
    left, right = TORO[test]
    p_err, u_err = star_errors(core, left, right, 1.4)
    p_tol, u_tol = TORO_TOLERANCE[test]
    assert p_err <= p_tol and u_err <= u_tol, (p_err, u_err)


@pytest.mark.parametrize("eps", [0.01, 0.1])
def test_second_order_in_a_runs_jumps(core, eps):
    """Most pairs of a run differ by a few per cent: there the solver takes the
    linearised solution (Toro 4.47, 9.20), whose error is of second order in the jump.
    Each side's density and pressure within a factor e^eps of 1, the velocity jump up
    to eps (c_L + c_R): measured worst p* 1.17 eps^2 (eps 0.01) and 1.36 eps^2 (0.1),
    u* 0.32 and 0.29 eps^2 (in units of the pair's speeds); the bounds leave ~20%."""
    rng = np.random.default_rng(7)
    worst_p = worst_u = 0.0
    for _ in range(500):
        left, right, gamma = random_pair(rng, eps, (-eps, eps))
        p_err, u_err = star_errors(core, left, right, gamma)
        worst_p, worst_u = max(worst_p, p_err), max(worst_u, u_err)
    assert worst_p <= 1.6 * eps ** 2 and worst_u <= 0.4 * eps ** 2, (worst_p, worst_u)


def test_mirror_symmetric_and_positive_on_every_branch(core):
    """Jumps of density and pressure up to e^7 (1e3) and velocities from approaching
    at 5 (c_L + c_R) to separating up to a vacuum (those beyond are left out): every branch (linearised, two-shock,
    two-rarefaction, the two-shock fallen below both pressures).  The mirror image
    gives the same p* and the opposite u*, bit for bit (the pair forces cancel);
    p* is finite and >= 0 (the two-shock estimate alone goes negative on 0.9% of
    such pairs, hence the fallback to the two-rarefaction one)."""
    rng = np.random.default_rng(23)
    for _ in range(3000):
        left, right, gamma = random_pair(rng, 7.0, (-5.0, 5.0))
        vacuum = 2.0 / (gamma - 1.0) * (sound(left, gamma) + sound(right, gamma))
        if right[1] - left[1] >= vacuum:
            continue
        p, u = core.riemann(left, right, gamma)
        p_m, u_m = core.riemann(*mirror(left, right), gamma)
        assert p_m == p and u_m == -u, (left, right, gamma)
        assert math.isfinite(p) and p >= 0.0 and math.isfinite(u), (left, right, gamma)


@pytest.mark.parametrize("test", list(TORO))
def test_mirror_symmetric_on_toros_tests(core, test):
    left, right = TORO[test]
    p, u = core.riemann(left, right, 1.4)
    p_m, u_m = core.riemann(*mirror(left, right), 1.4)
    assert p_m == p and u_m == -u


def test_vacuum(core):
    """States that open a vacuum (Toro 4.40) do not push: p* = 0, as the exact solver."""
    assert core.riemann((1.0, -5.0, 0.4), (1.0, 5.0, 0.4), 1.4) == (0.0, 0.0)


def test_uniform_gas_is_left_alone(core):
    """Two equal states at rest: p* = p, u* = 0 exactly (no force but the pressure)."""
    assert core.riemann((2.0, 0.0, 3.0), (2.0, 0.0, 3.0), 5.0 / 3.0) == (3.0, 0.0)


# ------------------------------------------------------------------- 2. the build

def test_module_reports_the_solver(core):
    assert {"GSPH", "GSPH_ANRS"} <= set(core.OPTIONS.split())


def test_anrs_needs_gsph():
    with pytest.raises(OptError) as info:
        parse_opt("-DONE_D_SHOCKTUBE -DGSPH_ANRS")
    message = str(info.value)
    assert "'OPT += -DGSPH'" in message and "'OPT += -DGSPH_ANRS'" in message
    assert set(parse_opt("-DTHREE_D_SEDOV -DGSPH -DGSPH_ANRS")) == {
        "THREE_D_SEDOV", "GSPH", "GSPH_ANRS"}


@pytest.mark.parametrize("path,scene", [
    ("shocktube/shock_gsph_anrs.param", "ONE_D_SHOCKTUBE"),
    ("kh/kh_mcnally_gsph_anrs.param", "TWO_D_KH"),
    ("sedov/sedov_gsph_anrs.param", "THREE_D_SEDOV")])
def test_parameter_files(path, scene):
    """Each names its build in its first line and holds the parameters of its
    exact-solver twin (*_gsph.param) but the output name."""
    full = os.path.join(ROOT, path)
    with open(full) as f:
        assert f.readline().split()[:6] == ["%", "build:", "OPT", "+=", f"-D{scene}",
                                            "-DGSPH"]
    params = read_params(full, {scene, "GSPH", "GSPH_ANRS"})
    twin = read_params(full.replace("_anrs", ""), {scene, "GSPH"})
    assert params.pop("OutputFileBase") == twin.pop("OutputFileBase") + "_anrs"
    assert params == twin


# -------------------------------------------------------------- 3. the shock tube

@pytest.fixture(scope="module")
def tube(build, tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("anrs"))
    write_param(folder, "shock_gsph_anrs.param", **SHOCK_ANRS)
    result = build(ANRS_1D).run("shock_gsph_anrs.param", folder)
    assert_clean(result)
    assert result.returncode == 0, result.stderr
    return folder


def test_tube_within_5_percent_of_the_exact_solver(tube):
    """Measured (Ngrid 400, t = 0.1): L1 rho, v, P 5.55e-3, 9.07e-3, 6.26e-3, blip
    0.0090, against the exact solver's 5.60e-3, 9.08e-3, 6.32e-3, 0.0092: within 1%,
    most pairs of the tube being mild jumps where the two solvers agree to second
    order."""
    cols = read_snapshot(os.path.join(tube, "shock_gsph_anrs_10.txt"))[1]
    err = dict(tube_l1(cols), blip=contact_blip(cols))
    for name, exact in EXACT_TUBE.items():
        assert abs(err[name] / exact - 1.0) <= 0.05, (name, err[name], exact)


def test_tube_conserves(tube):
    """Momentum to round-off (p* the same bits from both particles of a pair), energy
    to the leapfrog's truncation error (measured +1.5e-5 at t = 0.1, as exact)."""
    m = 1.0 / SHOCK_ANRS["Ngrid"]
    energies = []
    for k in range(11):
        cols = read_snapshot(os.path.join(tube, f"shock_gsph_anrs_{k}.txt"))[1]
        assert abs(np.sum(m * cols["v"])) <= 1e-14 * np.sum(m * np.abs(cols["v"])) + 1e-300
        energies.append(np.sum(m * (0.5 * cols["v"] ** 2 + cols["u"])))
    assert np.max(np.abs(np.array(energies) / energies[0] - 1.0)) < 1e-4
