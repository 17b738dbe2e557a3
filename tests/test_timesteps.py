"""Issue 15: individual time steps (-DINDIVIDUAL_TIMESTEPS).

Every particle steps in its own power-of-two bin of DtOutput; outputs are ticks where
all steps end; a limiter keeps neighbours within two bins and wakes a sleeping particle
that a fast neighbour reaches.  Here: that the limiter and the wake-ups are what keep
the Sedov blast right (the same runs without them go wrong), that the solution is the
global step's, that every output is a synchronisation point, and how well energy and
momentum are kept.  Thread and restart bit-identity are in test_threads.py and
test_restart.py.
"""
import os

import numpy as np
import pytest

from conftest import (ROOT, SHOCKTUBE, built_with_cflags, output_number, scene_params,
                      write_param)
from sph import compare
from sph.ics import cubic_spline_3d
from sph.snapshot import read_snapshot

SEDOV_IND = "-DTHREE_D_SEDOV -DINDIVIDUAL_TIMESTEPS -DOMP=2"
TUBE_IND = "-DONE_D_SHOCKTUBE -DINDIVIDUAL_TIMESTEPS -DOMP=2"
SEDOV = scene_params("sedov/sedov.param", Ngrid=24)
SEDOV_GSPH_IND = "-DTHREE_D_SEDOV -DGSPH -DINDIVIDUAL_TIMESTEPS -DOMP=2"
SEDOV_GSPH_24 = scene_params("sedov/sedov_gsph.param", "GSPH", Ngrid=24, OutputFileBase="sedov")
SEDOV_RAW = os.path.join(ROOT, "sedov", "sedov_raw")
TIMEBASE = 2 ** 52  # ticks per output interval (csrc/sph.h)


@pytest.fixture(scope="module")
def no_limiter():
    """The individual-step Sedov build with the limiter off: TIMEBIN_LIMIT 60 lets a
    particle step 2^60 times longer than its neighbours, so nothing is ever woken."""
    return built_with_cflags(SEDOV_IND, "-DTIMEBIN_LIMIT=60", "no-limiter")


def run_sedov(variant, folder, values=SEDOV):
    os.makedirs(folder)
    write_param(folder, "sedov.param", **values)
    result = variant.run("sedov.param", folder)
    assert result.returncode == 0, result.stderr
    cols = read_snapshot(os.path.join(folder, "sedov_4.txt"))[1]
    ref = read_snapshot(SEDOV_RAW)[1]
    r_s = float(ref["r"][np.argmax(ref["rho"])])
    errors = compare.radial_errors(cols, ref, r_s, nbins=40)
    radius = compare.shock_radius_estimates(cols["r"], cols["rho"])
    log = np.loadtxt(os.path.join(folder, "sedov_conservation.txt"), ndmin=2)
    last = result.stdout.strip().splitlines()[-1]
    return dict(errors, half_max=radius["half_max"] / r_s - 1.0, energy=log[-1, -1],
                woken=output_number(last, "woken"))


def test_limiter_and_wakeups_keep_the_blast_right(build, no_limiter, tmp_path):
    """Sedov at 24^3 to t = 0.04.  Without the limiter the blast runs into particles
    asleep on steps of up to DtOutput and does not feel them in time: measured energy
    +20%, shock (outer half maximum) +6.5% beyond the exact radius, binned L1(v_r)
    0.81 and L1(rho) 0.41.  With it (and the wake-ups, of which there are many), the
    run is the global step's run: measured L1(rho) 0.3385 against 0.3385, L1(P) 1.700
    against 1.703, L1(v_r) 0.481 against 0.481, shock +2.1% for both, energy +1.6e-3
    against +6.6e-4.  The thresholds lie between the two; L1 within 10% and the shock
    radius within 1 percentage point of the global run are issue 15's targets."""
    global_ = run_sedov(build("-DTHREE_D_SEDOV -DOMP=2"), str(tmp_path / "global"))
    limited = run_sedov(build(SEDOV_IND), str(tmp_path / "limited"))
    unlimited = run_sedov(no_limiter, str(tmp_path / "unlimited"))
    print(f"\nSedov 24^3: global {global_}\n  individual {limited}\n  no limiter {unlimited}")
    assert limited["woken"] > 0 and unlimited["woken"] == 0
    for column in ("rho", "P", "vr"):
        assert abs(limited[column] / global_[column] - 1.0) < 0.10, column
    assert abs(limited["half_max"] - global_["half_max"]) < 0.01
    assert abs(limited["energy"]) < 3e-3
    assert abs(unlimited["energy"]) > 0.05
    assert unlimited["half_max"] > limited["half_max"] + 0.02
    assert unlimited["vr"] > 1.3 * limited["vr"]


def test_gsph_with_individual_steps_is_the_global_steps_blast(build, tmp_path):
    """Godunov SPH with individual steps (sedov_gsph.param at 24^3 to t = 0.04): a
    sleeping particle's gradients are those of its last update.  Measured: binned
    L1(rho) 0.3060 against the global step's 0.3058, L1(P) 2.470 against 2.472, L1(v_r)
    0.3001 against 0.3001, shock (outer half maximum) +2.85% against +2.88%, energy
    -1.7e-3 against +3.7e-4.  L1 within 10% and the shock radius within 1 percentage
    point of the global run, as for standard SPH; the energy bound is that of the
    standard SPH test above, 3e-3."""
    values = dict(SEDOV_GSPH_24)
    global_ = run_sedov(build("-DTHREE_D_SEDOV -DGSPH -DOMP=2"), str(tmp_path / "global"), values)
    individual = run_sedov(build(SEDOV_GSPH_IND), str(tmp_path / "individual"), values)
    print(f"\nGSPH Sedov 24^3: global {global_}\n  individual {individual}")
    assert individual["woken"] > 0
    for column in ("rho", "P", "vr"):
        assert abs(individual[column] / global_[column] - 1.0) < 0.10, column
    assert abs(individual["half_max"] - global_["half_max"]) < 0.01
    assert abs(individual["energy"]) < 3e-3


def test_refreshed_sleepers_keep_the_energy_better(build, tmp_path):
    """The energy drift of individual steps, and its cause: the force on an active
    particle from sleeping neighbours whose h, density and grad-h factor are the
    drift's predictions.  -DREFRESH_SLEEPERS gives those neighbours h, density and
    grad-h factor at the present positions at every step, and leaves their rates,
    div v and curl v among them, those of their last update.  Sedov 32^3 (sedov.param)
    to t = 0.04, measured: energy +1.34e-3 without the refresh, +5.3e-4 with it, and
    +1.01e-3 when the refresh also replaces div v and curl v (commit 177b284: the
    sleepers' Balsara switch then changes in their active neighbours' pairs); the L1
    errors and the shock radius are unchanged to 3 digits.  The bound, 7.5e-4, lies 41%
    above the one and 26% and 44% below the other two: the build without the refresh
    fails it, and so does a refresh of the rates.  (At 24^3 the three are closer: +1.55e-3,
    +9.7e-4 and +1.10e-3.)"""
    values = scene_params("sedov/sedov.param")  # Ngrid 32
    plain = run_sedov(build(SEDOV_IND), str(tmp_path / "plain"), values)
    refreshed = run_sedov(build(SEDOV_IND + " -DREFRESH_SLEEPERS"), str(tmp_path / "refreshed"),
                          values)
    print(f"\nSedov 32^3: individual {plain}\n  refreshed {refreshed}")
    for column in ("rho", "P", "vr"):
        assert abs(refreshed[column] / plain[column] - 1.0) < 0.10, column
    assert abs(refreshed["half_max"] - plain["half_max"]) < 0.01
    assert abs(refreshed["energy"]) < 7.5e-4
    assert abs(plain["energy"]) > 7.5e-4  # what the refresh mends is there to mend


@pytest.mark.parametrize("opt, values", [(SEDOV_IND, SEDOV), (SEDOV_GSPH_IND, SEDOV_GSPH_24)],
                         ids=["sph", "gsph"])
def test_drift_on_demand_gives_the_bits_of_drifting_every_leaf(build, tmp_path, opt, values):
    """At a tick only the leaves that hold an active particle are drifted, the others
    when a neighbour search first reaches them (csrc/tree.c: ngb_collect); a particle is
    drifted from its step's start, so its drift does not depend on the ticks it was
    drifted to before.  Every snapshot of the blast at 24^3 to t = 0.04 on 2 threads is
    then byte for byte that of a build that drifts every leaf at every tick
    (-DDRIFT_EVERY_LEAF=1) on 1 thread.  A search that read a leaf it had not drifted
    would read its particles where they were at an earlier tick: with the drift in
    ngb_collect left out, the last snapshot of the plain run differs (measured: 357
    ticks instead of 148, energy -5.4e-4 instead of +1.6e-3)."""
    outputs = {}
    for name, variant, threads in (("demand", build(opt), 2),
                                   ("every", built_with_cflags(opt, "-DDRIFT_EVERY_LEAF=1",
                                                               "drift-every-leaf"), 1)):
        folder = tmp_path / name
        os.makedirs(folder)
        write_param(str(folder), "sedov.param", **values)
        result = variant.run("sedov.param", str(folder), threads=threads)
        assert result.returncode == 0, result.stderr
        outputs[name] = {f: (folder / f).read_bytes() for f in sorted(os.listdir(folder))
                         if f.endswith(".txt")}
    assert len(outputs["demand"]) == 6  # snapshots 0-4 and the conservation log
    assert outputs["demand"] == outputs["every"]


def cubic_spline_density(pos, h, mass, rows=1024):
    """rho_i = sum_j m_j W(r_ij, h_i) with the 3-D cubic spline of the initial
    conditions (sph.ics, in numpy: independent of the C core), summed over all pairs
    (the Sedov box is not periodic); r^2 from |x_i|^2 + |x_j|^2 - 2 x_i.x_j, whose
    rounding (1e-16 of |x|^2 = 0.75) is 1e-13 of rho at worst."""
    sq = np.sum(pos * pos, axis=1)
    rho = np.empty(len(h))
    for a in range(0, len(h), rows):
        b = min(a + rows, len(h))
        r2 = sq[a:b, None] + sq[None, :] - 2.0 * (pos[a:b] @ pos.T)
        i, j = np.nonzero(r2 < h[a:b, None] ** 2)
        w = cubic_spline_3d(np.sqrt(np.maximum(r2[i, j], 0.0)), h[a + i])
        rho[a:b] = np.bincount(i, mass[j] * w, minlength=b - a)
    return rho


def constraint_errors(folder, nngb):
    """At the last output of a Sedov run, where every particle has just been active:
    the worst |alpha_3 h^3 rho(h) / (m Nngb) - 1|, how well the smoothing-length
    constraint that the density pass solves holds (Springel & Hernquist 2002, eq. 6;
    csrc/density.c), with rho(h) the kernel sum at the snapshot's h; and the worst
    relative difference of the snapshot's rho from that sum.  m from the restart file."""
    path = os.path.join(folder, "sedov_4.txt")
    cols = read_snapshot(path)[1]
    mass = np.load(path[:-4] + ".restart.npz")["Mass"]
    pos = np.column_stack([cols["x"], cols["y"], cols["z"]])
    rho = cubic_spline_density(pos, cols["h"], mass)
    residual = 4.0 * np.pi / 3.0 * cols["h"] ** 3 * rho / (mass * nngb) - 1.0
    return float(np.max(np.abs(residual))), float(np.max(np.abs(cols["rho"] / rho - 1.0)))


def test_individual_steps_solve_h_within_a_millionth(build, tmp_path):
    """The global step iterates h until the constraint holds to 1e-10; the individual
    steps stop at a Newton step below 1e-3 of h (csrc/density.c: H_STEP_DONE), which
    leaves an error of the order of that step's square, and after a first step that
    ends the iteration carry the density's sum to the new h to first order
    (step_to_solution), an error of the same order.  At the last output of Sedov 24^3,
    measured: the constraint holds to 2.9e-6 with individual steps and rho is the
    kernel sum to 2.9e-6 (1.0e-10 and 1e-13 with the global step).  The bound, 3e-5, is
    ten times that and twice the worst measured inside the 32^3 run (1.3e-5); SWIFT's
    default stops h at a relative change of 1e-4, and a residual of 3e-5 is 1.4e-3 of
    a neighbour at Nngb 48."""
    errors = {}
    for name, opt in (("global", "-DTHREE_D_SEDOV -DOMP=2"), ("individual", SEDOV_IND)):
        folder = str(tmp_path / name)
        run_sedov(build(opt), folder)
        errors[name] = constraint_errors(folder, SEDOV["Nngb"])
    print(f"\nSedov 24^3, worst constraint residual, rho against the kernel sum: {errors}")
    # H_TOLERANCE, and the rounding of rho h^3 and of the sum here
    assert errors["global"][0] < 1.01e-10
    assert errors["global"][1] < 1e-12  # the sums at the solved h, up to their rounding
    assert max(errors["individual"]) < 3e-5
    assert errors["individual"][0] > 1e-9  # the individual steps' own, looser stop


def test_every_output_is_a_synchronisation_point(build):
    """Between outputs the particles step in several bins, most of them asleep at most
    ticks; at each output time every step ends: the run's time is the output time
    exactly, every step begins at its tick TIMEBASE (the next interval's tick 0), and
    the velocities are synchronised (Vel = VelPred)."""
    sph = build(SEDOV_IND).module()
    from sph import run as runmod
    values = dict(SEDOV, Ngrid=16)
    particles, given = runmod.make_particles(sph, "THREE_D_SEDOV", values)
    physics = {k: values[k] for k in runmod.PHYSICS_KEYS if k in values}
    physics["DtOutput"] = values["DtOutput"]
    sim = sph.Run(particles, physics, 0.0, given, 1e-12)
    n = len(particles)
    for k in (1, 2):
        t_out = values["DtOutput"] * k
        fewest = n
        while sim.time < t_out:
            sim.evolve(t_out, max_seconds=0.0)  # one tick at a time
            if sim.time < t_out:
                fewest = min(fewest, sim.time_bins[0])
        assert sim.time == t_out
        assert np.all(particles["TiBegin"] == TIMEBASE)
        assert np.array_equal(particles["Vel"], particles["VelPred"])
        nactive, lo, hi, _ = sim.time_bins
        assert lo < hi and fewest < n // 4, (lo, hi, fewest)


def last_output_line(result, key):
    """A number from the last output's line: "step", or with individual steps "updates"."""
    return output_number(result.stdout.strip().splitlines()[-1], key)


def test_the_tube_takes_the_global_step_by_itself(build, build_individual, tmp_path):
    """In the tube nearly every particle's step is near the shortest, and its bin, a
    power of 2 below its step, makes the individual steps update more particles than
    the global step (at Ngrid 400 56085 against 45500).  So every output interval
    takes the global step, and the run is the global step's build's, bit for bit: the
    snapshots' numbers and the conservation log (only the headers name the options)."""
    runs = {}
    for name, variant in (("global", build("-DONE_D_SHOCKTUBE -DOMP=2")),
                          ("chosen", build(TUBE_IND)), ("individual", build_individual(TUBE_IND))):
        folder = str(tmp_path / name)
        os.makedirs(folder)
        write_param(folder, "shocktube.param", **SHOCKTUBE)
        result = variant.run("shocktube.param", folder)
        assert result.returncode == 0, result.stderr
        numbers = {}
        for f in sorted(os.listdir(folder)):
            if f.endswith(".txt"):
                with open(os.path.join(folder, f)) as text:
                    numbers[f] = [line for line in text if not line.startswith("#")]
        runs[name] = dict(result=result, numbers=numbers)
    assert len(runs["global"]["numbers"]) == 12  # outputs 0..10 and the log
    assert runs["chosen"]["numbers"] == runs["global"]["numbers"]
    steps = last_output_line(runs["global"]["result"], "step")
    assert last_output_line(runs["chosen"]["result"], "step") == steps
    npart = len(runs["global"]["numbers"]["shocktube_0.txt"])
    assert last_output_line(runs["chosen"]["result"], "updates") == steps * npart
    assert last_output_line(runs["individual"]["result"], "updates") > steps * npart


def test_shock_tube_energy_and_momentum(build, build_individual, tmp_path):
    """The shock tube (Ngrid 400) with individual steps in every interval (the build
    would choose the global step here by itself): the L1 errors those of the
    global step within 10% (measured: rho 8.76e-3 against 8.75e-3, v 1.344e-2 against
    1.336e-2, P 1.130e-2 against 1.131e-2), and what the method keeps: with
    individual steps a pair's forces act at different times on its two particles, so
    neither momentum nor energy is kept to round-off as the global step keeps them
    (3e-16).  Measured: momentum changes by 2.1e-4 of sum m|v|, energy by 1.4e-4;
    the tolerances are 10 and 7 times that."""
    results = {}
    for name, variant in (("global", build("-DONE_D_SHOCKTUBE -DOMP=2")),
                          ("individual", build_individual(TUBE_IND))):
        folder = str(tmp_path / name)
        os.makedirs(folder)
        write_param(folder, "shocktube.param", **SHOCKTUBE)
        result = variant.run("shocktube.param", folder)
        assert result.returncode == 0, result.stderr
        cols = read_snapshot(os.path.join(folder, "shocktube_10.txt"))[1]
        errors = compare.l1_1d(cols, read_snapshot(os.path.join(ROOT, "shocktube", "solution.txt"))[1])
        log = np.loadtxt(os.path.join(folder, "shocktube_conservation.txt"), ndmin=2)
        scale = np.sum(np.abs(cols["v"])) * log[0, 2] / len(cols["v"])  # sum m |v|
        results[name] = dict(errors, momentum=abs(log[-1, 3] - log[0, 3]) / scale,
                             energy=abs(log[-1, -1]))
    print(f"\nshock tube: {results}")
    for column in ("rho", "v", "P"):
        assert results["individual"][column] < 1.10 * results["global"][column], column
    assert results["individual"]["momentum"] < 2e-3
    assert results["individual"]["energy"] < 1e-3
    assert results["global"]["momentum"] < 1e-12


@pytest.mark.parametrize("change, phrase", [
    # the run runs away (E/E0 - 1 = +271 at the first output, t = 0.01) before any
    # step collapses: the energy check stops it
    (dict(CourantFac=2.0), "total energy has changed"),
    (dict(Gamma=1666.666666666667), "check 'a field or the energy is NaN or Inf' failed at step 0"),
], ids=["CourantFac2", "Gamma1666"])
def test_stress_cases_stop_with_their_cause(build_individual, tmp_path, change, phrase):
    """Two of the stress matrix's cases with individual steps: the run stops naming the
    cause, as with the global step (a NaN also collapses a step: the health check is
    asked first, so the message names the NaN, not the step)."""
    write_param(str(tmp_path), "shocktube.param", **dict(SHOCKTUBE, **change))
    result = build_individual(TUBE_IND).run("shocktube.param", str(tmp_path))
    assert result.returncode == 1, result.stderr
    assert "sph: run stopped:" in result.stderr and phrase in result.stderr, result.stderr
    assert os.path.exists(os.path.join(str(tmp_path), "shocktube_crash.txt"))
