"""Issue 7: every run either stays physical or stops with a message that names the
cause, and nothing already written is ever lost.

1. A stress matrix: each case asserts what happens (the run completes, or stops with
   which message) and that every snapshot written is finite with rho > 0, A > 0.
2. A fatal stop leaves <base>_crash.txt beside intact snapshots and exits 1 with the
   check and a fix on stderr.
3. Bad input: one clear line on stderr, exit 2 (1 for output folders), no traceback,
   no output files.
4. Property-based tests (hypothesis): mutated parameter files never make
   sph.params.read_params raise anything but ParamError naming the file, and the CLI
   never shows a traceback.

Signals and restarts are in test_restart.py.  Every run here is small (seconds).
"""
import glob
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from conftest import (KH_PLAIN, ONE_D_AC, PLAIN, SEDOV_PLAIN, SHOCK_AC, SHOCKTUBE,
                      assert_clean, assert_one_error_line, scene_params, write_param)
from sph import khmode, riemann
from sph.params import KEYS, KEYS_BY_NAME, ParamError, applies, read_params
from sph.run import output_times
from sph.snapshot import read_header, read_snapshot

KH = scene_params("kh/kh.param", Ngrid=32, MaxTime=0.5)
SEDOV = scene_params("sedov/sedov.param", Ngrid=16)
TIMEOUT = 180  # seconds; every case here takes a few


# ----------------------------------------------------------------------- helpers

def run_case(build, opt, folder, base, param_name=None, **values):
    """Write <base>.param (or param_name) with `values` into `folder` and run it."""
    folder = str(folder)
    os.makedirs(folder, exist_ok=True)
    name = param_name or f"{base}.param"
    write_param(folder, name, **dict(values, OutputFileBase=base))
    return build(opt).run(name, folder, timeout=TIMEOUT)


def snapshots(folder, base):
    """{k: path} of the regular snapshots <base>_<k>.txt in `folder`."""
    found = {}
    for path in glob.glob(os.path.join(str(folder), f"{base}_*.txt")):
        match = re.fullmatch(re.escape(base) + r"_(\d+)\.txt", os.path.basename(path))
        if match:
            found[int(match.group(1))] = path
    return dict(sorted(found.items()))


def assert_physical(path, nrows=None):
    """A snapshot whose every number is finite, with rho, u, P, h, A > 0."""
    header, cols = read_snapshot(path)
    for name, values in cols.items():
        assert np.all(np.isfinite(values)), f"{path}: column {name} has NaN or Inf"
    for name in ("rho", "u", "P", "h", "A"):
        if name in cols:
            assert np.all(cols[name] > 0), \
                f"{path}: {name} <= 0 (min {cols[name].min():g})"
    if nrows is not None:
        assert len(cols["rho"]) == nrows, f"{path}: {len(cols['rho'])} rows, not {nrows}"
    return header, cols


def expected_outputs(values):
    return len(output_times(values))


def assert_completes(result, folder, base, values):
    """Exit 0, every output present and physical, no crash file; returns the snapshots."""
    assert_clean(result)
    assert result.returncode == 0, result.stderr
    snaps = snapshots(folder, base)
    assert list(snaps) == list(range(expected_outputs(values)))
    assert not os.path.exists(os.path.join(str(folder), f"{base}_crash.txt"))
    nrows = None
    for path in snaps.values():
        _, cols = assert_physical(path, nrows)
        nrows = len(cols["rho"])
    return snaps


def assert_stops(result, folder, base, *phrases):
    """Exit 1 with 'sph: run stopped:' naming `phrases`, a crash file, and every regular
    snapshot written before the stop physical.  Returns (snapshots, stderr)."""
    assert_clean(result)
    assert result.returncode == 1, (result.stdout, result.stderr)
    err = result.stderr
    assert "sph: run stopped:" in err, err
    for phrase in phrases:
        assert phrase in err, f"{phrase!r} not in {err!r}"
    crash = os.path.join(str(folder), f"{base}_crash.txt")
    assert os.path.exists(crash), os.listdir(str(folder))
    assert f"{base}_crash.txt" in err
    assert "crash" in read_header(crash), "the crash file says why it was written"
    snaps = snapshots(folder, base)
    assert 0 in snaps
    nrows = None
    for path in snaps.values():
        header, cols = assert_physical(path, nrows)
        assert "crash" not in header
        nrows = len(cols["rho"])
    return snaps, err


# ------------------------------------------------------------ 1. stress matrix, 1-D

def test_shocktube_without_viscosity_completes(build, tmp_path):
    """ArtBulkViscConst 0: no shock capturing, post-shock ringing, but A never changes
    (no dissipation) and the run stays physical."""
    values = dict(SHOCKTUBE, ArtBulkViscConst=0)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    snaps = assert_completes(result, tmp_path, "shocktube", values)
    a0 = read_snapshot(snaps[0])[1]["A"]
    a10 = read_snapshot(snaps[10])[1]["A"]
    assert np.array_equal(a0, a10), "without viscosity the entropy must not change"


def test_courant_1_completes_and_warns_about_energy(build, tmp_path):
    """CourantFac 1.0 (four times the slides'): still physical, but energy drifts by a
    few percent (measured +2.8e-2 at t = 0.1), which earns the drift warning."""
    values = dict(SHOCKTUBE, CourantFac=1.0)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    assert_completes(result, tmp_path, "shocktube", values)
    assert "warning: total energy has drifted" in result.stdout + result.stderr
    assert "lower CourantFac" in result.stdout + result.stderr


def test_courant_2_stops_with_a_collapsed_time_step(build, tmp_path):
    """CourantFac 2.0: the leapfrog is unstable, P runs away (to ~1e17) and the step
    collapses; the run must stop, not write nonsense."""
    values = dict(SHOCKTUBE, CourantFac=2.0)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    snaps, err = assert_stops(result, tmp_path, "shocktube", "time step collapsed",
                              "lower CourantFac")
    assert len(snaps) < expected_outputs(values)


def test_strong_shock_pressure_ratio_1e5(build, tmp_path):
    """LeftPressure 1, RightPressure 1e-5: a Mach ~150 shock.  Completes, stays physical,
    and the shock sits where the exact Riemann solution puts it (0.1196 at t = 0.1;
    measured 0.1207)."""
    values = dict(SHOCKTUBE, LeftPressure=1, RightPressure=1e-5)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    snaps = assert_completes(result, tmp_path, "shocktube", values)
    cols = read_snapshot(snaps[10])[1]
    left, right, gamma = (1.0, 0.0, 1.0), (0.25, 0.0, 1e-5), values["Gamma"]
    exact_shock = riemann.wave_positions(0.1, left, right, gamma)["right_shock"]
    rho_exact = riemann.sample(cols["x"], 0.1, left, right, gamma)[0]
    post = rho_exact[(cols["x"] > 0) & (cols["x"] < exact_shock)].max()  # ~4 rho_R
    shock = cols["x"][cols["rho"] > 0.5 * (post + right[0])].max()
    assert abs(shock - exact_shock) < 0.01, (shock, exact_shock)
    assert cols["rho"].max() < 1.2 * post  # no runaway compression


def test_strong_shock_without_viscosity_stays_physical(build, tmp_path):
    """Pressure ratio 1e5 and ArtBulkViscConst 0: nothing captures the shock.  The run
    completes (particles interpenetrate rather than blow up); energy drifts past the
    warning threshold (measured +3.5e-3), which must be said."""
    values = dict(SHOCKTUBE, ArtBulkViscConst=0, LeftPressure=1, RightPressure=1e-5)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    assert_completes(result, tmp_path, "shocktube", values)
    assert "warning: total energy has drifted" in result.stdout


def test_near_vacuum_right_state(build, tmp_path):
    """RightDensity 1e-3 (and RightPressure 1e-4): with Ngrid 2000 the right half holds a
    single particle of smoothing length ~1, so neighbour counts span 4..~150: the run
    completes, physical, and warns that the distribution is far from uniform."""
    values = dict(SHOCKTUBE, Ngrid=2000, RightDensity=1e-3, RightPressure=1e-4)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    snaps = assert_completes(result, tmp_path, "shocktube", values)
    x0 = read_snapshot(snaps[0])[1]["x"]
    assert np.count_nonzero(x0 > 0) >= 1
    assert "warning: at t = 0 neighbour counts" in result.stdout


def test_right_state_too_thin_for_any_particle_is_said(build, tmp_path):
    """RightDensity 1e-3 at Ngrid 400: the right-state spacing m / rho_R = 2.5 exceeds
    the half box, so the initial conditions hold no right particle at all -- a vacuum,
    not the state asked for.  That must not pass silently: either the run refuses
    (naming RightDensity / Ngrid) or it says so."""
    values = dict(SHOCKTUBE, RightDensity=1e-3)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    assert_clean(result)
    snaps = snapshots(tmp_path, "shocktube")
    for path in snaps.values():
        assert_physical(path)
    if result.returncode == 0:
        x0 = read_snapshot(snaps[0])[1]["x"]
        if not np.any(x0 > 0):
            said = result.stdout + result.stderr
            assert "RightDensity" in said, (
                "the right half got 0 particles and nothing said so:\n" + said)
    else:
        assert result.returncode == 2 and "RightDensity" in result.stderr, result.stderr


def test_nngb_2_is_refused_or_stopped_clearly(build, tmp_path):
    """Nngb 2 in 1-D: the constraint alpha_1 h rho = m Nngb has no solution (the self
    contribution alone exceeds it unless Nngb > alpha_1 sigma_1 w(0) = 8/3), so the h
    iteration cannot converge.  Expected: exit 2 naming Nngb (parameter check) or exit 1
    'sph: run stopped: ... smoothing length ...' -- never a traceback."""
    values = dict(SHOCKTUBE, Nngb=2)
    result = run_case(build, PLAIN, tmp_path, "shocktube", **values)
    assert_clean(result)
    assert result.returncode in (1, 2), result.stderr
    if result.returncode == 2:
        assert "Nngb" in result.stderr and result.stderr.startswith("sph: error:")
    else:
        assert "sph: run stopped:" in result.stderr and "smoothing length" in result.stderr
    for path in snapshots(tmp_path, "shocktube").values():
        assert_physical(path)


# ---------------------------------------------------------- 1. stress matrix, 2-D/3-D

def test_kh_without_conduction_completes_and_does_not_mix(build, tmp_path):
    """KH without AC at Ngrid 32 to t = 0.5: physical throughout, but the seeded mode does
    not grow (linear theory: x19 by t = 0.5; measured M(0.5)/M(0) ~ 0.55), the pressure
    at the interfaces develops the spurious blip of standard SPH although the run starts
    in pressure equilibrium (P std there measured 0.09 of P0 = 2.5 at t = 0.5; with AC
    it stays near 0.03-0.04, see test_kh.py) and the phases stay apart (mixed fraction
    ~0.08)."""
    result = run_case(build, KH_PLAIN, tmp_path, "kh", **KH)
    snaps = assert_completes(result, tmp_path, "kh", KH)
    first, last = read_snapshot(snaps[0])[1], read_snapshot(snaps[5])[1]
    growth = khmode.mode_amplitude(last) / khmode.mode_amplitude(first)
    theory = math.exp(khmode.linear_rate() * 0.5)
    print(f"\nKH no AC, Ngrid 32: M(0.5)/M(0) = {growth:.3f} (linear theory {theory:.1f}), "
          f"P std at interfaces = {khmode.pressure_spread(last)['std']:.3f}, "
          f"mixed = {khmode.mixed_fraction(last):.3f}")
    assert growth < 2.0
    assert khmode.pressure_spread(last)["std"] > 0.05
    assert khmode.mixed_fraction(last) < 0.15


def vr_scatter(cols, r_lo=0.1, r_hi=0.3, nbins=10):
    """rms of v_r about its mean in radial bins over [r_lo, r_hi] (behind the shock),
    relative to the largest bin mean."""
    r, vr = cols["r"], cols["vr"]
    residuals, means = [], []
    for lo, hi in zip(np.linspace(r_lo, r_hi, nbins + 1)[:-1],
                      np.linspace(r_lo, r_hi, nbins + 1)[1:]):
        inside = (r >= lo) & (r < hi)
        if np.count_nonzero(inside) >= 3:
            means.append(vr[inside].mean())
            residuals.append(vr[inside] - vr[inside].mean())
    return float(np.sqrt(np.mean(np.concatenate(residuals) ** 2)) / max(means))


SEDOV_VR_SCATTER_MIN = 0.12  # measured 0.234 at Ngrid 16, t = 0.04


def test_sedov_without_conduction_completes_with_noisy_vr(build, tmp_path):
    """Sedov at Ngrid 16 (4096 particles) without AC to t = 0.04: completes, no NaN,
    A > 0, but v_r behind the shock (0.1 < r < 0.3) scatters about its radial mean by
    ~23 % of the peak -- the noise the slides show for standard SPH."""
    result = run_case(build, SEDOV_PLAIN, tmp_path, "sedov", **SEDOV)
    snaps = assert_completes(result, tmp_path, "sedov", SEDOV)
    scatter = vr_scatter(read_snapshot(snaps[4])[1])
    print(f"\nSedov no AC, Ngrid 16, t = 0.04: v_r scatter / peak = {scatter:.3f}")
    assert scatter > SEDOV_VR_SCATTER_MIN


def test_sedov_huge_blast_energy(build, tmp_path):
    """BlastEnergy 1e6 (a blast 1e12 times the ambient pressure): by self-similarity
    t = 1e-4 is the course run's t = 0.1 (E^-1/2 scaling), so the shock reaches
    r ~ 0.45.  Completes, physical, energy conserved to < 1e-2."""
    values = dict(SEDOV, BlastEnergy=1e6, MaxTime=1e-4, DtOutput=2.5e-5)
    result = run_case(build, SEDOV_PLAIN, tmp_path, "sedov", **values)
    snaps = assert_completes(result, tmp_path, "sedov", values)
    log = np.loadtxt(os.path.join(str(tmp_path), "sedov_conservation.txt"), ndmin=2)
    assert abs(log[0, -2] / 1e6 - 1) < 1e-2      # the blast energy is in the ICs
    assert np.all(np.abs(log[:, -1]) < 1e-2)
    cols = read_snapshot(snaps[4])[1]
    assert cols["vr"].max() > 100  # the blast did happen


# ------------------------------------------------------------------ 2. fatal stops

def test_fatal_stop_keeps_earlier_snapshots(build, tmp_path):
    """CourantFac 1.5 blows up after snapshot 1: <base>_crash.txt appears beside
    snapshots 0 and 1, which are whole and identical to the same run's files written
    by an (equally deterministic) run stopped with MaxTime 0.01 before the trouble."""
    values = dict(SHOCKTUBE, CourantFac=1.5)
    result = run_case(build, PLAIN, tmp_path / "crash", "shocktube", **values)
    snaps, err = assert_stops(result, tmp_path / "crash", "shocktube",
                              "time step collapsed", "lower CourantFac")
    assert err.startswith("\nsph: run stopped:") or err.startswith("sph: run stopped:")
    assert len(snaps) >= 2, "expected a stop after the first outputs"
    assert not glob.glob(os.path.join(str(tmp_path / "crash"), ".tmp_*"))

    short = dict(values, MaxTime=0.01 * (len(snaps) - 1))
    ok = run_case(build, PLAIN, tmp_path / "short", "shocktube", **short)
    assert ok.returncode == 0, ok.stderr
    for k, path in snaps.items():
        with open(path) as a, open(snapshots(tmp_path / "short", "shocktube")[k]) as b:
            mine, theirs = a.read().splitlines(), b.read().splitlines()
        differ = [(x, y) for x, y in zip(mine, theirs) if x != y]
        assert len(mine) == len(theirs)
        assert differ == [("# param MaxTime 0.1", f"# param MaxTime {short['MaxTime']}")], \
            f"snapshot {k} was changed by the crash: {differ[:3]}"


def test_fatal_stop_names_the_check_particle_and_fix(build, tmp_path):
    """Too much artificial conduction (ArtBulkCondConst 100) drives an entropy negative
    at the contact within a few steps: the health check stops the run naming the check,
    the particle (ID, position, fields), the time and step and the fix."""
    values = dict(SHOCK_AC, ArtBulkCondConst=100)
    result = run_case(build, ONE_D_AC, tmp_path, "shock_ac", **values)
    snaps, err = assert_stops(result, tmp_path, "shock_ac", "check 'entropy > 0' failed",
                              "particle ID", "at step", "t = ", "Likely fix",
                              "lower ArtBulkCondConst")
    assert 0 in snaps
    crash = read_snapshot(os.path.join(str(tmp_path), "shock_ac_crash.txt"))[1]
    assert np.any(crash["A"] <= 0)  # the crash file holds the offending state, labelled


# ------------------------------------------------------------------- 3. bad input

def _listing(folder):
    return sorted(os.listdir(str(folder)))



def test_missing_parameter_file(build, tmp_path):
    result = build(PLAIN).run("nothere.param", str(tmp_path))
    assert_one_error_line(result, 2, "nothere.param", "does not exist")
    assert _listing(tmp_path) == []


@pytest.mark.parametrize("base, phrase", [
    ("somefile.txt/out", "Not a directory"),
    ("nodir/out", "No such file or directory"),
])
def test_unwritable_output_folder(build, tmp_path, base, phrase):
    (tmp_path / "somefile.txt").write_text("a regular file\n")
    write_param(str(tmp_path), "shocktube.param", **dict(SHOCKTUBE, OutputFileBase=base))
    before = _listing(tmp_path)
    result = build(PLAIN).run("shocktube.param", str(tmp_path))
    assert_one_error_line(result, 1, base, phrase, "OutputFileBase")
    assert _listing(tmp_path) == before
    assert (tmp_path / "somefile.txt").read_text() == "a regular file\n"


def test_kh_param_on_a_1d_build(build, tmp_path):
    shutil.copy(os.path.join(os.path.dirname(__file__), "..", "kh", "kh.param"),
                str(tmp_path))
    result = build(PLAIN).run("kh.param", str(tmp_path))
    assert_one_error_line(result, 2, "kh.param", "OPT += -DTWO_D_KH",
                           "OPT += -DONE_D_SHOCKTUBE")
    assert _listing(tmp_path) == ["kh.param"]


def test_reducevisc_key_on_a_plain_build(build, tmp_path):
    write_param(str(tmp_path), "shocktube.param", **dict(SHOCKTUBE, MinAlpha=0.1))
    result = build(PLAIN).run("shocktube.param", str(tmp_path))
    assert_one_error_line(result, 2, "shocktube.param", "line 10", "MinAlpha",
                           "OPT += -DREDUCEVISC")
    assert _listing(tmp_path) == ["shocktube.param"]


def test_odd_ngrid_for_kh(build, tmp_path):
    """The KH lattice needs an even Ngrid; an odd one must be a parameter error naming
    Ngrid, not a ValueError traceback from sph.ics."""
    write_param(str(tmp_path), "kh.param", **dict(KH, Ngrid=33))
    result = build(KH_PLAIN).run("kh.param", str(tmp_path))
    assert_one_error_line(result, 2, "kh.param", "Ngrid")
    assert _listing(tmp_path) == ["kh.param"]


def _limited(gigabytes=2):
    """preexec_fn: cap the child's address space, so a runaway allocation fails fast
    instead of eating the machine."""
    limit = gigabytes << 30
    return lambda: resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _run_limited(build_, param, cwd, timeout=60, args=()):
    return subprocess.run([sys.executable, "-m", "sph", param, *args], cwd=str(cwd),
                          env=build_.env(), capture_output=True, text=True,
                          timeout=timeout, preexec_fn=_limited())


def test_absurd_number_of_outputs(build, tmp_path):
    """DtOutput 1e-300 asks for 1e299 snapshots: the run loop must refuse (naming
    DtOutput) instead of building the list of output times until memory runs out."""
    write_param(str(tmp_path), "shocktube.param", **dict(SHOCKTUBE, DtOutput=1e-300))
    result = _run_limited(build(PLAIN), "shocktube.param", tmp_path)
    assert_one_error_line(result, 2, "DtOutput")
    assert _listing(tmp_path) == ["shocktube.param"]


@pytest.mark.parametrize("change", [dict(Ngrid=2), dict(Nngb=1000)],
                         ids=["Ngrid2", "Nngb1000"])
def test_impossible_neighbour_counts(build, tmp_path, change):
    """Nngb above the number of particles: the h iteration cannot converge at t = 0 (or,
    at Ngrid 2, the right state gets no particle at all). A clear message (exit 1 or 2)
    naming Nngb, Ngrid or the smoothing length, no traceback."""
    write_param(str(tmp_path), "shocktube.param", **dict(SHOCKTUBE, **change))
    result = build(PLAIN).run("shocktube.param", str(tmp_path))
    assert_clean(result)
    assert result.returncode in (1, 2), result.stderr
    assert any(word in result.stderr for word in ("Nngb", "Ngrid", "smoothing length"))


def test_restart_from_a_missing_snapshot(build, tmp_path):
    write_param(str(tmp_path), "shocktube.param", **SHOCKTUBE)
    result = _run_limited(build(PLAIN), "shocktube.param", tmp_path,
                          args=("--restart", "shocktube_3.txt"))
    assert_one_error_line(result, 2, "shocktube_3.txt")
    assert _listing(tmp_path) == ["shocktube.param"]


# ------------------------------------------------------ 4. property-based: read_params

OPTION_SETS = [{"ONE_D_SHOCKTUBE"}, {"ONE_D_SHOCKTUBE", "PERIODIC"},
               {"ONE_D_SHOCKTUBE", "REDUCEVISC"}, {"ONE_D_SHOCKTUBE", "REDUCEVISC", "AC"},
               {"TWO_D_KH", "PERIODIC"}, {"TWO_D_KH", "REDUCEVISC", "AC", "PERIODIC"},
               {"THREE_D_SEDOV"}, {"THREE_D_SEDOV", "REDUCEVISC"}, {"THREE_D_SEDOV", "AC"},
               {"ONE_D_SHOCKTUBE", "GSPH"}, {"TWO_D_KH", "GSPH", "PERIODIC"},
               {"THREE_D_SEDOV", "GSPH"}]
BASE_VALUES = dict(OutputFileBase="out", Ngrid="400", Gamma="1.666666666666667",
                   ArtBulkViscConst="1.0", CourantFac="0.25", BegTime="0", MaxTime="0.1",
                   DtOutput="0.01", Nngb="5", MinAlpha="0.1", ViscDecayLength="2.0",
                   ArtBulkCondConst="1.0", LeftDensity="1", LeftPressure="1",
                   RightDensity="0.25", RightPressure="0.1", BlastEnergy="1", RampWidth="0.025")
WEIRD_VALUES = ["", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e400",
                "1e-400", "1e308", "-1e308", "0", "-0", "-1", "1.5", "0x10", "1,5", "1_0",
                "1e", ".", "-", "+", "True", "None", "'1'", "1.0.0", "٣", "１", "9" * 5000,
                "\x00", "\t", "1%2", "1#2", "é", "2e1"]
_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                     st.integers(min_value=-10 ** 30, max_value=10 ** 30))
value_text = st.one_of(st.sampled_from(WEIRD_VALUES), _numbers.map(repr),
                       _numbers.map(str), st.text(max_size=12))
key_text = st.one_of(st.sampled_from([k.name for k in KEYS]), st.text(max_size=15),
                     st.sampled_from([k.name.lower() for k in KEYS]),
                     st.sampled_from([k.name + "x" for k in KEYS]))


@st.composite
def parameter_file(draw):
    """(bytes of a parameter file, options): a valid file for the options, then a few
    mutations -- or, now and then, nothing but random bytes."""
    options = set(draw(st.sampled_from(OPTION_SETS)))
    if draw(st.integers(0, 19)) == 0:
        return draw(st.binary(max_size=300)), options
    keys = [k.name for k in KEYS if applies(k, options)]
    lines = [f"{key} {BASE_VALUES[key]}" for key in keys
             if KEYS_BY_NAME[key].default is None or draw(st.booleans())]
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(["drop", "duplicate", "rename", "value", "extra_word",
                                     "comment", "blank", "garbage_line", "swap", "key_case",
                                     "inline_comment", "whitespace"]))
        if not lines and kind not in ("comment", "blank", "garbage_line"):
            continue
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        words = lines[i].split(None, 1) if lines else []
        if kind == "drop":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
        elif kind == "rename" and words:
            lines[i] = f"{draw(key_text)} {words[1] if len(words) > 1 else ''}"
        elif kind == "value" and words:
            lines[i] = f"{words[0]} {draw(value_text)}"
        elif kind == "extra_word":
            lines[i] += " " + draw(st.sampled_from(["extra", "1", "%", "#", "!", "0.5"]))
        elif kind == "comment":
            mark = draw(st.sampled_from(["%", "#"]))
            lines.insert(draw(st.integers(0, len(lines))), mark + " " + draw(st.text(max_size=20)))
        elif kind == "blank":
            lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(["", " ", "\t"])))
        elif kind == "garbage_line":
            lines.insert(draw(st.integers(0, len(lines))), draw(st.text(max_size=30)))
        elif kind == "swap" and len(words) == 2:
            lines[i] = f"{words[1]} {words[0]}"
        elif kind == "key_case" and words:
            lines[i] = lines[i].upper()
        elif kind == "inline_comment":
            lines[i] += draw(st.sampled_from([" % c", " # c", "%", "#x"]))
        elif kind == "whitespace" and words:
            lines[i] = draw(st.sampled_from(["\t", "   ", " \t "])).join(lines[i].split()) + "\r"
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    text = eol.join(lines) + (eol if draw(st.booleans()) else "")
    encoding = draw(st.sampled_from(["utf-8", "utf-8", "utf-8", "latin-1", "utf-16"]))
    return text.encode(encoding, errors="replace"), options


def check_valid(params, options):
    """A dict that read_params returned: every key this build needs, nothing else,
    right types, within range."""
    needed = {k.name for k in KEYS if applies(k, options)}
    assert set(params) == needed
    for name, value in params.items():
        key = KEYS_BY_NAME[name]
        assert isinstance(value, key.kind), (name, value)
        if key.kind is float:
            assert math.isfinite(value), (name, value)
        assert key.check[0](value), (name, value)
    base = params["OutputFileBase"]
    assert base and not any(c.isspace() for c in base) and "%" not in base and "#" not in base
    assert params["MaxTime"] > params["BegTime"]
    if "MinAlpha" in params:
        assert params["MinAlpha"] <= params["ArtBulkViscConst"]


PROPERTY_EXAMPLES = int(os.environ.get("SPH_PARAM_EXAMPLES", 600))


@pytest.fixture(scope="module")
def scratch():
    folder = tempfile.mkdtemp(prefix="sph_hypothesis_")
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


@settings(max_examples=PROPERTY_EXAMPLES, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=parameter_file(), name=st.sampled_from(["run.param", "my run.param",
                                                     "shocktube.param", "ä.param"]))
def read_params_property(scratch, seen, case, name):
    data, options = case
    path = os.path.join(scratch, name)
    with open(path, "wb") as f:
        f.write(data)
    seen["read_params"] += 1
    try:
        params = read_params(path, options)
    except ParamError as err:
        seen["ParamError"] += 1
        assert path in str(err), str(err)
        assert "\n" not in str(err)
        return
    seen["valid"] += 1
    check_valid(params, options)


def test_read_params_raises_only_param_error(scratch):
    """The property over PROPERTY_EXAMPLES files; then that it did see its examples, a
    good share of them valid files and a good share errors."""
    seen = {"read_params": 0, "valid": 0, "ParamError": 0}
    read_params_property(scratch=scratch, seen=seen)
    print(f"\nhypothesis read_params: {seen['read_params']} examples, "
          f"{seen['valid']} valid, {seen['ParamError']} ParamError")
    assert seen["read_params"] >= PROPERTY_EXAMPLES
    assert seen["valid"] >= 0.05 * seen["read_params"]
    assert seen["ParamError"] >= 0.3 * seen["read_params"]


# ---------------------------------------------------------- 4. property-based: CLI

CLI_EXAMPLES = int(os.environ.get("SPH_CLI_EXAMPLES", 20))
CLI_BASE = dict(SHOCKTUBE, Ngrid=100, MaxTime=0.002, DtOutput=0.001, LeftDensity=1.0,
                LeftPressure=1.0, RightDensity=0.25, RightPressure=0.1)
_scales = st.sampled_from([0.5, 2.0, 10.0, 1e-3, 1e3, 0.5, 2.0, 10.0, 1e-3, 1e3,
                           0.0, -1.0, 1e-300, 1e300])


@st.composite
def cli_file(draw):
    """A shock tube file with tiny MaxTime, then 1..3 mutations that keep it looking like
    a parameter file: mostly a number scaled (by 1e-3 ... 1e3, now and then by 0, -1,
    1e-300 or 1e300; each key once, Ngrid by at most 10 so that runs stay short), else
    replaced by a weird token, a key dropped / doubled / misspelt, an extra word, a
    comment."""
    lines = [f"{k} {v}" for k, v in CLI_BASE.items()]
    scaled = set()
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["scale"] * 8 + ["token", "drop", "duplicate",
                                                     "rename", "extra", "comment"]))
        i = draw(st.integers(0, len(lines) - 1))
        key, value = (lines[i].split(None, 1) + ["", ""])[:2]
        if kind == "scale" and key in CLI_BASE and key not in scaled | {"OutputFileBase"}:
            factor = draw(_scales)
            if key == "Ngrid" and factor > 10:
                factor = 10.0
            try:
                number = float(value) * factor
            except ValueError:  # already replaced by a token
                continue
            scaled.add(key)
            lines[i] = f"{key} {int(number) if key == 'Ngrid' else repr(number)}"
        elif kind == "token":
            lines[i] = f"{key} {draw(st.sampled_from(WEIRD_VALUES[:30]))}"
        elif kind == "drop" and len(lines) > 1:
            del lines[i]
        elif kind == "duplicate":
            lines.append(lines[i])
        elif kind == "rename":
            lines[i] = f"{key.lower()} {value}"
        elif kind == "extra":
            lines[i] += " extra"
        elif kind == "comment":
            lines.insert(i, "% " + draw(st.text(alphabet="abc %#", max_size=10)))
    return "\n".join(lines) + "\n"


def assert_only_sph_lines(result, text=""):
    """Every line on stderr is one of sph's own ("sph: ..."): no traceback, and no raw
    Python or numpy warning (issue 14)."""
    foreign = [line for line in result.stderr.splitlines()
               if line.strip() and not line.startswith("sph: ")]
    assert not foreign, text + "\n" + result.stderr


def check_cli(build_, folder, text):
    """Run `text` as shocktube.param: exit 0, 1 or 2, only sph's lines on stderr, an
    error line that says what stopped it, and every snapshot written physical."""
    with open(os.path.join(folder, "shocktube.param"), "w") as f:
        f.write(text)
    result = _run_limited(build_, "shocktube.param", folder, timeout=120)
    assert result.returncode in (0, 1, 2), (text, result.returncode, result.stderr)
    assert_only_sph_lines(result, text)
    if result.returncode != 0:
        assert result.stderr.lstrip().startswith(("sph: error:", "sph: run stopped:")), \
            text + "\n" + result.stderr
    for path in snapshots(folder, "shocktube").values():
        assert_physical(path)
    return result


# Files this generator found to end in a traceback or a raw warning; kept as fixed
# cases whatever the generator's version.  The Gamma cases: A = (gamma-1) u /
# rho^(gamma-1) overflows at t = 0 and the health check's RunError escaped from
# sph.Run() in run.py (1e300 is now refused by the reader, 1666 stops at step 0).
# ArtBulkViscConst 1e300 (hypothesis 6.173's derandomized run, issue 14): velocities
# of 1e160 passed the health check, numpy warned of an overflow in the energy sum,
# then the h iteration failed; now the reader refuses it.
FOUND = {
    "Nngb2.5": dict(CLI_BASE, Nngb=2.5),
    "Gamma1e300": dict(CLI_BASE, Gamma=1.666666666666667e300),
    "Gamma1666": dict(CLI_BASE, Gamma=1666.666666666667),
    "ArtBulkViscConst1e300": dict(CLI_BASE, ArtBulkViscConst=1e300, RightPressure=0.05),
}


@pytest.mark.parametrize("values", list(FOUND.values()), ids=list(FOUND))
def test_cli_found_cases(build, tmp_path, values):
    text = "".join(f"{k} {v}\n" for k, v in values.items())
    check_cli(build(PLAIN), str(tmp_path), text)


EXTREME_SCALES = (0.0, -1.0, 1e-300, 1e300, 1e-3, 1e3)  # the generator's far draws
# Physical runs that only take long: 2000 snapshots (a minute and a half of file
# writing), or a right state 1000 times denser than the left (25000 particles, 23 s;
# the other way round, 12500 particles beside a left state with c = 40: over 30 s).
LONG_BUT_LEGITIMATE = {("MaxTime", 1e3), ("DtOutput", 1e-3), ("LeftDensity", 1e-3),
                       ("RightDensity", 1e3)}


def test_extreme_values_give_only_sph_lines(build, tmp_path):
    """Each number of the generator's base file times each of its extreme factors (the
    case of issue 14 among them): whether the reader refuses it, the run completes or
    the run stops, stderr holds sph's own lines only and every snapshot is physical.
    Two runs at a time (the machine's two cores); 69 short runs."""
    from concurrent.futures import ThreadPoolExecutor
    cases = []
    for key, value in CLI_BASE.items():
        if key == "OutputFileBase":
            continue
        for factor in EXTREME_SCALES:
            if (key, factor) in LONG_BUT_LEGITIMATE:
                continue
            number = value * factor
            changed = int(number) if key == "Ngrid" else number
            if key == "Ngrid" and factor > 10:
                changed = 10 * value  # as the generator caps it: runs stay short
            cases.append(dict(CLI_BASE, **{key: changed}))
    cases.append(FOUND["ArtBulkViscConst1e300"])
    variant = build(PLAIN)  # compiled here, not in the threads

    def one(k):
        folder = str(tmp_path / f"case{k}")
        os.makedirs(folder)
        text = "".join(f"{name} {v!r}\n" if isinstance(v, float) else f"{name} {v}\n"
                       for name, v in cases[k].items())
        return check_cli(variant, folder, text).returncode

    with ThreadPoolExecutor(2) as pool:
        codes = list(pool.map(one, range(len(cases))))
    print(f"\nextreme values: {len(codes)} runs, exit status counts "
          f"{ {c: codes.count(c) for c in sorted(set(codes))} }")
    assert len(codes) == len(cases)


@settings(max_examples=CLI_EXAMPLES, deadline=None, derandomize=True, database=None,
          phases=[Phase.explicit, Phase.generate],  # each example is a subprocess
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(text=cli_file())
def cli_property(variant, scratch, status, text):
    folder = tempfile.mkdtemp(dir=scratch)
    result = check_cli(variant, folder, text)
    status[result.returncode] = status.get(result.returncode, 0) + 1
    shutil.rmtree(folder, ignore_errors=True)


def test_cli_never_shows_a_traceback(build, scratch):
    """The property over CLI_EXAMPLES runs; then that it ran them all."""
    status = {}  # exit status -> count
    cli_property(variant=build(PLAIN), scratch=scratch, status=status)
    print(f"\nhypothesis CLI: {sum(status.values())} examples, exit status counts "
          f"{dict(sorted(status.items()))}")
    assert sum(status.values()) >= CLI_EXAMPLES
