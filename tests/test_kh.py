"""Kelvin-Helmholtz scene: initial conditions, conduction at the contact, conservation,
thread independence, and the mode-amplitude diagnostics of sph.khmode.

The runs are small (Ngrid 48: a 48 x 24 dense lattice and a 36 x 16 light one, 1728
particles) and go to t = 1, a few seconds each on 2 cores.  kh2 (REDUCEVISC) and kh3
(REDUCEVISC + AC) differ only in the conduction, so comparing them isolates AC.
"""
import os

import numpy as np
import pytest

from conftest import scene_params, write_param
from sph import ics, khmode
from sph.snapshot import read_snapshot

NGRID = 48
KH = scene_params("kh/kh2.param", "REDUCEVISC", OutputFileBase="kh", Ngrid=NGRID, MaxTime=1.0)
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
