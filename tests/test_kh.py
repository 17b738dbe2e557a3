"""Kelvin-Helmholtz scene: initial conditions, conduction at the contact, conservation,
thread independence, and the mode-amplitude diagnostics of sph.khmode.

The runs are small (Ngrid 48: a 48 x 24 dense lattice and a 36 x 16 light one, 1728
particles) and go to t = 1, a few seconds each on 2 cores.  kh2 (REDUCEVISC) and kh3
(REDUCEVISC + AC) differ only in the conduction, so comparing them isolates AC.
McNally et al. (2012)'s smooth state (kh/kh_mcnally.param, RampWidth) is checked at
t = 0, and the grid-code reference kh/kh_reference.txt by its format and against the
paper's numbers (never by running the grid code).
"""
import importlib.util
import os

import numpy as np
import pytest

from conftest import ROOT, scene_params, write_param
from sph import ics, khmode
from sph.snapshot import read_snapshot

NGRID = 48
KH = scene_params("kh/kh2.param", "REDUCEVISC", OutputFileBase="kh", Ngrid=NGRID, MaxTime=1.0)
KH_PLAIN_OPT = "-DTWO_D_KH -DOMP=2"
KH2_OPT = "-DTWO_D_KH -DREDUCEVISC -DOMP=2"
KH3_OPT = "-DTWO_D_KH -DREDUCEVISC -DAC -DOMP=2"


def _run(build, opt, folder, base, threads=None, **extra):
    os.makedirs(folder, exist_ok=True)
    values = dict(KH, OutputFileBase=base, **extra)
    write_param(folder, f"{base}.param", **values)
    result = build(opt).run(f"{base}.param", folder, threads=threads)
    assert result.returncode == 0, result.stderr
    return [os.path.join(folder, f"{base}_{k}.txt") for k in range(11)]


@pytest.fixture(scope="module")
def runs(build, tmp_path_factory):
    """kh2 (no AC) and kh3 (AC) at Ngrid 48 to t = 1."""
    root = tmp_path_factory.mktemp("kh")
    return dict(
        kh2=_run(build, KH2_OPT, str(root / "kh2"), "kh2", threads=2),
        kh3=_run(build, KH3_OPT, str(root / "kh3"), "kh3", threads=2,
                 ArtBulkCondConst=1.0))


def _cols(path):
    return read_snapshot(path)[1]


# --------------------------------------------------------------- initial conditions

def test_ic_layout_masses_velocities_and_seed():
    ic = ics.kelvin_helmholtz(dict(KH))
    pos, vel, mass = ic["pos"], ic["vel"], ic["mass"]
    x, y = pos[:, 0], pos[:, 1]
    assert np.all(mass == mass[0]) and mass[0] == 2.0 / NGRID ** 2
    band = np.abs(y - 0.5) < 0.25
    assert np.count_nonzero(band) == NGRID * NGRID // 2
    assert np.all((0 <= x) & (x < 1) & (0 <= y) & (y < 1))
    assert np.all(vel[band, 0] == 0.5) and np.all(vel[~band, 0] == -0.5)
    assert np.array_equal(vel[:, 1], ics.kh_seed(x, y))
    # the light medium: nx * ny particles of the same mass in area 1/2; the rounding of
    # nx ny to 0.5 / m is at most nx/2 particles, i.e. a density error <= 1 / (2 ny)
    m = mass[0]
    nx, ny = ics.light_lattice_shape(0.5 / m, np.sqrt(m))
    assert np.count_nonzero(~band) == nx * ny
    assert abs(m * nx * ny / 0.5 - 1.0) <= 1.0 / (2 * ny)
    assert 0.8 <= (0.5 / ny) * nx <= 1.25


def test_ic_sph_density(runs):
    """Snapshot 0 carries the SPH density of the lattices: 2 in the band and
    m nx ny / 0.5 outside.  A lattice with Nngb = 20 is summed with a relative error
    of ~5e-4 (measured at Ngrid 48, 64, 128); 0.5 % is ten times that."""
    cols = _cols(runs["kh2"][0])
    y, rho = cols["y"], cols["rho"]
    m = 2.0 / NGRID ** 2
    nx, ny = ics.light_lattice_shape(0.5 / m, np.sqrt(m))
    light = m * nx * ny / 0.5
    band = np.abs(y - 0.5) < 0.25
    assert np.median(rho[band]) == pytest.approx(2.0, rel=5e-3)
    assert np.median(rho[~band]) == pytest.approx(light, rel=5e-3)
    # the entropy is set from P = 2.5 and the SPH density: pressure equilibrium across
    # the contact from the start, to round-off (A rho^gamma of A = P / rho^gamma)
    assert np.max(np.abs(cols["P"] / 2.5 - 1.0)) < 1e-13


# --------------------------------------------------------------- conduction

def test_ac_removes_the_pressure_jump(runs):
    """Price 2008: conduction smooths u across the contact, and with it the spurious
    pressure jump.  Both runs start in pressure equilibrium; without AC the blip builds
    up.  Measured at Ngrid 48 (band of one light spacing): std(P) ratios without/with
    AC 3.7 and 4.2 at t = 0.5 and 1, (max - min) ratios 3.3 and 4.2; Ngrid 128 gives
    4.1-4.5.  The promise checked: a factor 2."""
    for k in (5, 10):
        without = khmode.pressure_spread(_cols(runs["kh2"][k]))
        with_ac = khmode.pressure_spread(_cols(runs["kh3"][k]))
        assert with_ac["std"] * 2 <= without["std"], (k, with_ac, without)
        assert with_ac["range"] * 2 <= without["range"], (k, with_ac, without)


def test_ac_does_not_slow_the_instability(runs):
    """Without the pressure blip's surface tension the mode grows at least as fast:
    measured M(t = 1) = 0.008 without AC, 0.043 with it (Ngrid 48)."""
    m_without = khmode.mode_amplitude(_cols(runs["kh2"][10]))
    m_with = khmode.mode_amplitude(_cols(runs["kh3"][10]))
    assert m_with >= m_without


# --------------------------------------------------------------- conservation

@pytest.mark.parametrize("name", ["kh2", "kh3"])
def test_momentum_and_energy(runs, name):
    """Pairwise antisymmetric forces with one global time step conserve momentum to
    round-off; the snapshots (written with %.17g) keep that: measured
    |sum m v - P0| / sum m|v| = 6e-15 (kh2 and kh3) by t = 1.  Energy is conserved
    up to the time-step error of the entropy formulation: measured |E/E0 - 1| =
    3.4e-5 (kh2), 4.4e-6 (kh3); the bound is 1e-3."""
    mass = ics.kelvin_helmholtz(dict(KH))["mass"]
    p0 = e0 = None
    for path in runs[name]:
        c = _cols(path)
        v = np.column_stack([c["vx"], c["vy"]])
        p = np.sum(mass[:, None] * v, axis=0)
        scale = np.sum(mass * np.sqrt(np.sum(v * v, axis=1)))
        energy = np.sum(mass * (0.5 * np.sum(v * v, axis=1) + c["u"]))
        if p0 is None:
            p0, e0 = p, energy
            continue
        assert np.all(np.abs(p - p0) < 1e-12 * scale), (path, p - p0, scale)
        assert abs(energy / e0 - 1.0) < 1e-3, (path, energy / e0 - 1.0)


# --------------------------------------------------------------- diagnostics

def _grid(n):
    x = (np.arange(n) + 0.5) / n
    xx, yy = np.meshgrid(x, x)
    return xx.ravel(), yy.ravel()


@pytest.mark.parametrize("phase", [0.0, 0.7, 2.0])
def test_mode_amplitude_of_a_uniform_mode(phase):
    """vy = A sin(4 pi x + phase), uniform in y, gives M = A (McNally's normalisation).
    On a cell-centred lattice the sums of sin^2, cos^2 and sin cos over whole periods
    are exact, so only round-off remains."""
    x, y = _grid(64)
    amp = 0.01
    cols = dict(x=x, y=y, vy=amp * np.sin(4 * np.pi * x + phase), rho=np.ones_like(x))
    assert khmode.mode_amplitude(cols) == pytest.approx(amp, rel=1e-12)


def test_mode_amplitude_with_the_weight_as_envelope():
    """vy = A sin(4 pi x) E(y), E McNally's own weight exp(-4 pi |y - 1/4|) (mirrored
    at 3/4): M = A int E^2 / int E = A (1 + exp(-pi)) / 2.  The y sums are midpoint
    rules of a function with a kink at the interfaces; with 256 rows their error is
    ~ (4 pi dy)^2 / 24 ~ 1e-4 relative, so 1e-3 is the tolerance."""
    x, y = _grid(256)
    amp = 0.02
    cols = dict(x=x, y=y, vy=amp * np.sin(4 * np.pi * x) * khmode.mode_weight(y),
                rho=np.ones_like(x))
    expected = amp * (1 + np.exp(-np.pi)) / 2
    assert khmode.mode_amplitude(cols) == pytest.approx(expected, rel=1e-3)


def test_mode_amplitude_on_the_two_density_lattice():
    """On the IC lattice (two densities) the volumes m / rho are the cells, so a
    uniform mode again gives A to round-off; a vy with no 4 pi x content gives 0."""
    ic = ics.kelvin_helmholtz(dict(KH, Ngrid=64))
    x, y = ic["pos"][:, 0], ic["pos"][:, 1]
    rho = np.where(np.abs(y - 0.5) < 0.25, 2.0, 1.0)
    cols = dict(x=x, y=y, rho=rho, m=ic["mass"], vy=0.03 * np.cos(4 * np.pi * x + 0.3))
    assert khmode.mode_amplitude(cols) == pytest.approx(0.03, rel=1e-9)
    cols["vy"] = 0.03 * np.sin(2 * np.pi * x) + 0.01
    assert khmode.mode_amplitude(cols) < 1e-12


def test_growth_rate_of_a_synthetic_curve():
    """A pure exponential is fitted exactly.  With a dip (the seed's decaying part) and
    a logistic saturation at 0.1, the automatic window (M from 1.1 M_min to M_max/4)
    still contains the flanks where d ln M/dt < sigma: for this curve the fit gives
    0.88 sigma.  The window rule errs low, never high: 0.8 sigma <= rate <= sigma."""
    t = np.round(np.arange(0, 2.0001, 0.05), 10)
    rate, (t0, t1), n = khmode.growth_rate(t, 1e-3 * np.exp(5.0 * t))
    assert rate == pytest.approx(5.0, rel=1e-9) and n > 10
    grow = 1e-3 * np.exp(5.0 * t)
    m = grow / (1 + grow / 0.1) + 0.02 * np.exp(-20 * t)
    rate, (t0, t1), n = khmode.growth_rate(t, m)
    assert n >= 3 and t0 > 0.1 and m[t == t1][0] <= m.max() / 4
    assert 0.8 * 5.0 <= rate <= 5.0
    assert khmode.growth_rate(t, 1e-3 * np.exp(3.0 * t), window=(0.2, 0.6))[0] == \
        pytest.approx(3.0, rel=1e-9)


def test_scene_constants_match_the_ics():
    """khmode does not import sph.ics (the diagnostics never depend on the code that
    made the run), so its copy of the scene is checked here."""
    assert khmode.DENSE_RHO == ics.KH_DENSE["rho"] and khmode.LIGHT_RHO == ics.KH_LIGHT["rho"]
    assert khmode.SHEAR == ics.KH_DENSE["vx"] - ics.KH_LIGHT["vx"]
    assert khmode.WAVELENGTH == ics.KH_SEED["wavelength"]
    assert khmode.BACKGROUND_PRESSURE == ics.KH_PRESSURE


def test_linear_rate():
    assert khmode.linear_rate() == pytest.approx(4 * np.pi * np.sqrt(2) / 3, rel=1e-12)
    assert khmode.linear_rate(1, 1, 2, 1.0) == pytest.approx(2 * np.pi, rel=1e-12)


def test_pressure_spread_and_band():
    x, y = _grid(64)
    pres = np.full_like(x, 2.5)
    near = khmode.interface_mask(y, 0.02)
    pres[near] += 0.25 * np.sign(y[near] - 0.25) * np.sign(0.75 - y[near])
    spread = khmode.pressure_spread(dict(x=x, y=y, P=pres), band=0.02)
    assert spread["range"] == pytest.approx(0.2)
    assert spread["std"] == pytest.approx(0.1)
    # a default band of one light-medium spacing, sqrt(1.5 / N)
    assert khmode.default_band(dict(x=x)) == pytest.approx(np.sqrt(1.5) / 64)


def test_cli_runs_table_and_plot(runs, tmp_path):
    folder = os.path.dirname(runs["kh3"][0])
    table, png = tmp_path / "kh.txt", tmp_path / "kh.png"
    cwd = os.getcwd()
    try:
        os.chdir(folder)
        assert khmode.main(["--runs", "kh3", "--table", str(table), "--plot", str(png)]) == 0
    finally:
        os.chdir(cwd)
    header, cols = read_snapshot(str(table))
    assert len(cols["t"]) == 11 and np.all(cols["M_kh3"] > 0)
    assert png.stat().st_size > 1000


# --------------------------------------------------------------- McNally's smooth state

MCNALLY = scene_params("kh/kh_mcnally.param", "TWO_D_KH", Ngrid=64, MaxTime=0.001,
                       DtOutput=0.001)
DELTA = MCNALLY["RampWidth"]


def _load_script(name):
    """A benchmark script as a module (its PyClaw import is inside its functions)."""
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, "benchmarks",
                                                                     name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_mcnally_profile_and_column_mass():
    """The ramps of McNally et al. 2012 (their eqs. 1-4): continuous at y = 1/4, 1/2,
    3/4 and across the periodic edge, rho = 1.5 (the mean of 1 and 2) on the
    interfaces, 1 and 2 far from them to e^(-10); the column mass is its integral (a
    central difference of step 1e-6 is exact to ~1e-9 relative: the third derivative
    of the column mass is rho'' ~ 800, times 1e-12 / 6, plus round-off 1e-16 / 1e-6)."""
    f = lambda y: ics.mcnally_profile(y, 1.0, 2.0, DELTA)  # noqa: E731
    for y0 in (0.25, 0.5, 0.75, 1.0):
        assert f(y0 - 1e-12) == pytest.approx(f(y0 + 1e-12), abs=1e-9)
    assert f(0.25) == pytest.approx(1.5, rel=1e-12) and f(0.75) == pytest.approx(1.5)
    assert abs(f(0.0) - 1.0) < 1e-4 and abs(f(0.5) - 2.0) < 1e-4
    y = np.linspace(0.01, 0.99, 97)
    slope = (ics.mcnally_column_mass(y + 1e-6, DELTA)
             - ics.mcnally_column_mass(y - 1e-6, DELTA)) / 2e-6
    assert np.max(np.abs(slope / f(y) - 1.0)) < 1e-7
    assert ics.mcnally_column_mass(1.0, DELTA) == pytest.approx(1.5, rel=1e-12)


def test_mcnally_ic_equal_masses_rows_velocities():
    """Equal masses that add up to McNally's mass (1.5); each row of the stretched
    lattice sits where the column mass is (k + 1/2) m nx (so every strip between rows
    holds one row's mass), has the same nx x positions, vx = the ramp at its height,
    vy = 0.01 sin(4 pi x); the pressure is given as 2.5."""
    ic = ics.kelvin_helmholtz(dict(MCNALLY))
    pos, vel, mass = ic["pos"], ic["vel"], ic["mass"]
    assert np.all(mass == mass[0])
    assert mass.sum() == pytest.approx(1.5, rel=1e-12)
    rows, nx, m = ics.mcnally_rows(MCNALLY["Ngrid"], DELTA)
    assert len(pos) == nx * len(rows) and m == mass[0]
    assert np.allclose(ics.mcnally_column_mass(rows, DELTA),
                       (np.arange(len(rows)) + 0.5) * m * nx, rtol=0, atol=1e-13)
    assert np.array_equal(np.unique(pos[:, 1]), np.sort(rows))
    assert np.array_equal(vel[:, 0], ics.mcnally_profile(pos[:, 1], 0.5, -0.5, DELTA))
    assert np.allclose(vel[:, 1], 0.01 * np.sin(4 * np.pi * pos[:, 0]), rtol=0, atol=1e-15)
    assert np.all(ic["P"] == 2.5)
    # the slides' kh.param has no RampWidth: it stays the sharp scene
    sharp = scene_params("kh/kh.param", "TWO_D_KH")
    assert "RampWidth" not in sharp
    assert np.array_equal(ics.kelvin_helmholtz(sharp)["pos"],
                          ics.sharp_kelvin_helmholtz(sharp)["pos"])


def _binned(y, values, weights, nbins):
    k = np.minimum((np.mod(y, 1.0) * nbins).astype(int), nbins - 1)
    return np.bincount(k, weights * values, nbins) / np.bincount(k, weights, nbins)


TOL_RHO, TOL_VX = 0.03, 0.02  # binned, absolute (see test_mcnally_initial_snapshot)


def test_mcnally_initial_snapshot(build, tmp_path):
    """Snapshot 0 of kh_mcnally.param at Ngrid 64 (3078 particles) against McNally's
    profile.  The SPH density smooths the ramps over h ~ 0.036 ~ 1.4 Delta: measured
    rho_SPH / rho(y_i) - 1 of 8.1e-3 rms, 2.4e-2 at most (2.7e-3 and 9.1e-3 at Ngrid
    128); bounds 1.5e-2 and 4e-2.  Binned in 16 strips (volume weights m / rho), rho
    and vx are McNally's strip averages to 0.019 and 0.010 (measured; 0.006 and 0.009
    at Ngrid 128: a strip holds 3-4 rows, so its edges cut rows), bounds TOL_RHO and
    TOL_VX.  vy is the seed, and P = 2.5 to round-off (the entropy is set from P and
    the SPH density)."""
    write_param(str(tmp_path), "kh_mcnally.param", **MCNALLY)
    result = build(KH_PLAIN_OPT).run("kh_mcnally.param", str(tmp_path))
    assert result.returncode == 0, result.stderr
    cols = _cols(str(tmp_path / "kh_mcnally_0.txt"))
    y, rho = cols["y"], cols["rho"]
    rel = rho / ics.mcnally_profile(y, 1.0, 2.0, DELTA) - 1.0
    assert np.sqrt(np.mean(rel ** 2)) < 1.5e-2 and np.max(np.abs(rel)) < 4e-2
    vol = 1.0 / rho
    fine = (np.arange(16 * 400) + 0.5) / (16 * 400)
    for name, f1, f2, tol in (("rho", 1.0, 2.0, TOL_RHO), ("vx", 0.5, -0.5, TOL_VX)):
        strips = ics.mcnally_profile(fine, f1, f2, DELTA).reshape(16, 400).mean(axis=1)
        got = _binned(y, cols[name], vol, 16)
        assert np.max(np.abs(got - strips)) < tol, (name, np.max(np.abs(got - strips)))
    assert np.allclose(cols["vy"], 0.01 * np.sin(4 * np.pi * cols["x"]), rtol=0, atol=1e-15)
    assert np.max(np.abs(cols["P"] / 2.5 - 1.0)) < 1e-13


# --------------------------------------------------------------- grid-code reference

PAPER = {0.1: 0.0090, 0.5: 0.0105, 1.0: 0.047, 1.5: 0.148}  # McNally et al. 2012, Pencil 4096^2
TOL_FINE = 0.03  # 256^2 and 512^2 against the paper: measured at most 1.2% and 0.9%


def test_reference_file_format_and_settings(tmp_path):
    """kh/kh_reference.txt is what benchmarks/kh_reference.py writes: its header names
    the code, solver, limiter, state and the command, and writing its numbers back
    with the script's own writer and settings gives the same bytes."""
    path = os.path.join(ROOT, "kh", "kh_reference.txt")
    ref = khmode.read_reference(path)
    head = ref["header"]
    assert head["code"].startswith("PyClaw (clawpack ")
    assert "Roe" in head["solver"] and "unsplit" in head["solver"]
    assert head["limiter"] == "MC" and "Delta 0.025" in head["state"]
    res = [int(n) for n in head["resolutions"].split()]
    assert res == sorted(ref["M"]) and len(res) >= 2
    assert np.allclose(ref["t"], np.arange(len(ref["t"])) * 0.05, rtol=0, atol=1e-12)
    assert ref["t"][-1] == pytest.approx(2.0)
    script = _load_script("kh_reference")
    version = head["code"].split("clawpack ")[1].split(")")[0]
    lines = script.settings("mcnally", res, version)
    assert all(head[key] == value for key, value in lines)
    again = script.write_reference(str(tmp_path / "again.txt"), ref["t"], ref["M"], lines)
    with open(path, "rb") as a, open(again, "rb") as b:
        assert a.read() == b.read()


def test_reference_against_the_paper():
    """McNally et al. 2012's Pencil-code run at 4096^2: M = 0.0090, 0.0105, 0.047, 0.148
    at t = 0.1, 0.5, 1, 1.5.  PyClaw (Roe, MC, unsplit) at 128^2 is within 7% of them
    (the issue's measurement; here at most 6.0%, at t = 1.5); the finer resolutions
    within TOL_FINE, and M(1), M(1.5) move towards the paper with resolution."""
    ref = khmode.read_reference(os.path.join(ROOT, "kh", "kh_reference.txt"))
    t = ref["t"]
    for n, amp in ref["M"].items():
        for t0, m0 in PAPER.items():
            got = amp[np.argmin(np.abs(t - t0))]
            assert got == pytest.approx(m0, rel=0.07 if n <= 128 else TOL_FINE), (n, t0, got)
    coarse, fine = min(ref["M"]), max(ref["M"])
    for t0 in (1.0, 1.5):
        k = np.argmin(np.abs(t - t0))
        assert abs(ref["M"][fine][k] - PAPER[t0]) <= abs(ref["M"][coarse][k] - PAPER[t0])


def test_reference_state_is_the_ics_state():
    """The reference script writes McNally's state itself (the reference must not
    depend on the code it checks); it is the same as sph.ics's, and so is the sharp
    one."""
    script = _load_script("kh_reference")
    y = np.linspace(0.0, 0.999, 1000)
    x = np.linspace(0.0, 1.0, 1000)
    rho, vx, vy = script.initial_state("mcnally", x, y)
    assert np.allclose(rho, ics.mcnally_profile(y, 1.0, 2.0, DELTA), rtol=1e-14)
    assert np.allclose(vx, ics.mcnally_profile(y, 0.5, -0.5, DELTA), rtol=0, atol=1e-15)
    assert np.allclose(vy, 0.01 * np.sin(4 * np.pi * x), rtol=0, atol=1e-15)
    rho, vx, vy = script.initial_state("sharp", x, y)
    assert np.allclose(vy, ics.kh_seed(x, y), rtol=0, atol=1e-15)
    assert np.array_equal(rho, np.where(np.abs(y - 0.5) < 0.25, 2.0, 1.0))


def test_reference_error():
    """mean |ln M - ln M_ref| over 0.1 <= t <= 1.5: zero for the reference itself, ln 2
    for a run twice as large throughout, and the reference interpolated in ln M
    between its times (a pure exponential is matched to round-off)."""
    t_ref = np.round(np.arange(0, 2.0001, 0.05), 10)
    m_ref = 0.01 * np.exp(2.0 * t_ref)
    assert khmode.reference_error(t_ref, m_ref, t_ref, m_ref) == 0.0
    assert khmode.reference_error(t_ref, 2 * m_ref, t_ref, m_ref) == pytest.approx(np.log(2))
    t = np.round(np.arange(0, 1.9, 0.1), 10) + 0.025
    assert khmode.reference_error(t, 0.01 * np.exp(2.0 * t), t_ref, m_ref) < 1e-12
    with pytest.raises(khmode.KHError):
        khmode.reference_error(t_ref[:3], m_ref[:3], t_ref, m_ref)


def test_benchmark_error_is_the_chart_error(runs):
    """The KH error of benchmarks/accuracy_vs_speed.py is khmode.reference_error of the
    run's M(t) against the finest column of kh/kh_reference.txt: the same function and
    reference that `python -m sph.khmode --reference` prints and plots."""
    bench = _load_script("accuracy_vs_speed")
    paths = khmode.run_snapshots("kh3", os.path.dirname(runs["kh3"][0]))
    ref = khmode.read_reference(os.path.join(ROOT, "kh", "kh_reference.txt"))
    t, amp = khmode.amplitude_series(paths)
    expected = khmode.reference_error(t, amp, *khmode.reference_curve(ref))
    assert bench.kh_error(paths) == dict(err_mode=expected)
