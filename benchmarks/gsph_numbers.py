"""The Godunov SPH numbers of docs/validation.md and docs/performance.md, GSPH beside
the slides' builds.

    python benchmarks/gsph_numbers.py [--part tube stress sedov kh cost solver] [--ngrid N ...]

tube: shock_gsph.param and shocktube.param at Ngrid 200, 400, 800, 1600 (or --ngrid),
t = 0.1: L1 of rho, v, P over |x| <= 0.25 against sph.riemann, the contact blip
max |P - p*| / p* within +-0.036 of the exact contact, and the convergence orders
(log-log fit).  stress: the stress matrix's cases that apply to a GSPH build (pressure
ratio 1e5, near vacuum, CourantFac 1.0 and 2.0, Gamma 1666), each one's exit status,
sph's messages and a check of every regular snapshot (finite; rho, u, P, h, A > 0).
sedov: sedov_gsph, sedov, sedov3 (or --sedov-files) at Ngrid 32 (or --ngrid), the
accuracy benchmark's errors and the energy drift.  kh: kh_gsph, kh, kh2, kh3 and
kh_mcnally_gsph at Ngrid 64 (or --ngrid) to t = 2: M(t), the interface pressure spread
(sph.khmode.analyse), the error against kh/kh_reference.txt for McNally's state.  cost: CPU seconds per particle
update of GSPH and plain runs, alternating, 3 each (tube 1600 and 4000, KH 64,
Sedov 24).  solver: the exact pair Riemann solver against -DGSPH_ANRS's, Sedov 32^3
(or --ngrid) beside plain SPH alternating 3 times, the tube at Ngrid 400, KH 64.
Every run is 1 thread, with its own build (sph.variants, benchmarks/.builds).  Sedov
32^3 takes about 3 CPU minutes with GSPH, KH 128 about as long per run.
"""
import argparse
import glob
import os
import statistics
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import accuracy_vs_speed as avs  # noqa: E402
from sph import khmode, riemann  # noqa: E402
from sph.compare import l1_1d  # noqa: E402
from sph.params import read_params, write_params  # noqa: E402
from sph.snapshot import read_snapshot  # noqa: E402
from sph.variants import built  # noqa: E402

# (scene flag, folder, OPT beyond the scene's) of each parameter file used here
FILES = {"shock_gsph": ("ONE_D_SHOCKTUBE", "shocktube", "GSPH"),
         "shocktube": ("ONE_D_SHOCKTUBE", "shocktube", ""),
         "sedov_gsph": ("THREE_D_SEDOV", "sedov", "GSPH"),
         "sedov": ("THREE_D_SEDOV", "sedov", ""),
         "sedov3": ("THREE_D_SEDOV", "sedov", "REDUCEVISC AC"),
         "kh_gsph": ("TWO_D_KH", "kh", "GSPH"), "kh": ("TWO_D_KH", "kh", ""),
         "kh2": ("TWO_D_KH", "kh", "REDUCEVISC"), "kh3": ("TWO_D_KH", "kh", "REDUCEVISC AC"),
         "kh_mcnally_gsph": ("TWO_D_KH", "kh", "GSPH"),
         "shock_gsph_anrs": ("ONE_D_SHOCKTUBE", "shocktube", "GSPH GSPH_ANRS"),
         "sedov_gsph_anrs": ("THREE_D_SEDOV", "sedov", "GSPH GSPH_ANRS"),
         "kh_mcnally_gsph_anrs": ("TWO_D_KH", "kh", "GSPH GSPH_ANRS")}
STRESS = {"pressure ratio 1e5": dict(RightPressure=1e-5),
          "near vacuum": dict(RightDensity=1e-3, RightPressure=1e-4, Ngrid=2000),
          "RightDensity 1e-3 at Ngrid 400": dict(RightDensity=1e-3, RightPressure=1e-4),
          "CourantFac 1.0": dict(CourantFac=1.0), "CourantFac 2.0": dict(CourantFac=2.0),
          "Gamma 1666": dict(Gamma=1666)}
TUBE = riemann.SHOCKTUBE


def run(name, folder, **changes):
    """Run parameter file `name` with `changes` (outputs run_<k>.txt) in folder on 1
    thread; return (result of timed_run or None if it stopped, params)."""
    flag, scene_folder, extra = FILES[name]
    build = built(" ".join(f"-D{f}" for f in [flag] + extra.split()) + " -DOMP=2",
                  base=avs.BUILD_FOLDER)
    params = read_params(os.path.join(ROOT, scene_folder, name + ".param"),
                         {flag} | set(extra.split()))
    params.update(changes, OutputFileBase="run")
    write_params(os.path.join(folder, "run.param"), params)
    try:
        return avs.timed_run(build, folder, 1), params
    except RuntimeError:
        return None, params


def snapshots(folder):
    paths = [p for p in glob.glob(os.path.join(folder, "run_*.txt")) if p[-5].isdigit()]
    return sorted(paths, key=lambda p: int(p[:-4].rsplit("_", 1)[1]))


def tube_errors(cols):
    x = np.linspace(-0.5, 0.5, 20001)
    rho, v, p = riemann.sample(x, 0.1, TUBE["left"], TUBE["right"], TUBE["gamma"])
    err = l1_1d(cols, {"x": x, "rho": rho, "v": v, "P": p})
    p_star, _ = riemann.star_state(TUBE["left"], TUBE["right"], TUBE["gamma"])
    xc = riemann.wave_positions(0.1, TUBE["left"], TUBE["right"], TUBE["gamma"])["contact"]
    near = np.abs(cols["x"] - xc) <= 0.036
    err["blip"] = float(np.max(np.abs(cols["P"][near] - p_star)) / p_star)
    return err


def part_tube(ngrids):
    for name in ("shock_gsph", "shocktube"):
        errs = []
        for ngrid in ngrids:
            with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
                run(name, folder, Ngrid=ngrid)
                errs.append(tube_errors(read_snapshot(snapshots(folder)[-1])[1]))
            e = errs[-1]
            print(f"{name:10s} Ngrid {ngrid:5d} L1 rho {e['rho']:.3e} v {e['v']:.3e} "
                  f"P {e['P']:.3e} blip {e['blip']:.4f}", flush=True)
        if len(ngrids) > 1:
            orders = {c: -np.polyfit(np.log(ngrids), np.log([e[c] for e in errs]), 1)[0]
                      for c in ("rho", "v", "P")}
            print(f"{name:10s} order (fit): " +
                  " ".join(f"{c} {o:.2f}" for c, o in orders.items()), flush=True)


def snapshot_check(paths):
    bad = []
    for path in paths:
        cols = read_snapshot(path)[1]
        if not all(np.all(np.isfinite(v)) for v in cols.values()):
            bad.append(f"{os.path.basename(path)}: NaN/Inf")
        elif not all(np.all(cols[k] > 0) for k in ("rho", "u", "P", "h", "A")):
            bad.append(f"{os.path.basename(path)}: a non-positive field")
    return bad


def part_stress():
    for case, changes in STRESS.items():
        with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
            result, _ = run("shock_gsph", folder, **changes)
            paths = snapshots(folder)
            with open(os.path.join(folder, "stdout.txt")) as fo, \
                    open(os.path.join(folder, "stderr.txt")) as fe:
                text = fo.read() + fe.read()
            messages = [line for line in text.splitlines() if line.startswith("sph:")
                        and any(w in line for w in ("warning", "stopped", "error"))]
            last = [line for line in text.splitlines() if line.startswith("t = ")][-1:]
            status = "completed" if result else "stopped"
            bad = snapshot_check(paths)
            print(f"{case}: {status}, {len(paths)} snapshots, "
                  f"{'; '.join(bad) or 'all finite and positive'}; last: {' '.join(last)}")
            for line in messages:
                print("   ", line)


def part_sedov(ngrids, names):
    for ngrid in ngrids:
        for name in names:
            with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
                (_, cpu, steps, npart, _, _), params = run(name, folder, Ngrid=ngrid)
                err = avs.errors("sedov", folder, params)
                drift = np.loadtxt(os.path.join(folder, "run_conservation.txt"), ndmin=2)[-1, -1]
            print(f"{name:10s} Ngrid {ngrid} N {npart} steps {steps} CPU {cpu:.1f} s "
                  f"drift {drift:+.2e} " + " ".join(f"{k} {v:.4g}" for k, v in err.items()),
                  flush=True)


def at(series, key, t):
    """series[key] at the output nearest to time t."""
    return series[key][np.argmin(np.abs(series["t"] - t))]


def part_kh(ngrids):
    for ngrid in ngrids:
        for name in ("kh_gsph", "kh", "kh2", "kh3", "kh_mcnally_gsph"):
            with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
                (_, cpu, _, _, _, _), _ = run(name, folder, Ngrid=ngrid)
                paths = snapshots(folder)
                res = khmode.analyse(paths)
                extra = (f" error {avs.kh_error(paths)['err_mode']:.3f}"
                         if "mcnally" in name else "")
            print(f"{name:15s} Ngrid {ngrid} CPU {cpu:.1f} s "
                  + " ".join(f"M({t:g}) {at(res, 'M', t):.4f}" for t in (0.5, 1, 1.5, 2))
                  + " " + " ".join(f"P_std({t:g}) {at(res, 'P_std', t):.3f}"
                                   for t in (1, 1.5, 2))
                  + f" mixed(2) {at(res, 'mixed', 2):.3f}" + extra, flush=True)


def part_cost():
    for gsph, plain, ngrid in (("shock_gsph", "shocktube", 1600),
                               ("shock_gsph", "shocktube", 4000), ("kh_gsph", "kh", 64),
                               ("sedov_gsph", "sedov", 24)):
        per_update = {gsph: [], plain: []}
        for _ in range(3):
            for name in (gsph, plain):
                with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
                    (_, cpu, _, _, updates, _), _ = run(name, folder, Ngrid=ngrid)
                per_update[name].append(1e6 * cpu / updates)
        g, p = (statistics.median(per_update[n]) for n in (gsph, plain))
        print(f"{gsph:10s} against {plain:9s} Ngrid {ngrid}: {g:.2f} against {p:.2f} "
              f"CPU microseconds per particle update (medians of 3), ratio {g / p:.2f}",
              flush=True)


def part_solver(ngrid):
    """The pair solvers, exact (-DGSPH) against -DGSPH_ANRS: Sedov at Ngrid (32) beside
    plain SPH, the three alternating, 3 runs each (CPU medians; the errors are those of
    the last runs, every run giving the same bits); the tube at Ngrid 400; KH's M(t)
    for McNally's state at Ngrid 64."""
    names = ("sedov", "sedov_gsph", "sedov_gsph_anrs")
    cpus, rows = {n: [] for n in names}, {}
    for _ in range(3):
        for name in names:
            with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
                (_, cpu, steps, _, updates, _), params = run(name, folder, Ngrid=ngrid)
                cpus[name].append(cpu)
                rows[name] = (steps, updates, avs.errors("sedov", folder, params))
    plain = statistics.median(cpus["sedov"]) / rows["sedov"][1]
    for name in names:
        steps, updates, err = rows[name]
        cpu = statistics.median(cpus[name])
        print(f"{name:16s} Ngrid {ngrid} CPU {' '.join(f'{c:.1f}' for c in cpus[name])} s "
              f"(median {cpu:.1f}) steps {steps} updates {updates} "
              f"{1e6 * cpu / updates:.2f} us/update ratio {cpu / updates / plain:.2f} "
              + " ".join(f"{k} {v:.4g}" for k, v in err.items()), flush=True)
    for name in ("shock_gsph", "shock_gsph_anrs"):
        with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
            run(name, folder, Ngrid=400)
            e = tube_errors(read_snapshot(snapshots(folder)[-1])[1])
        print(f"{name:16s} Ngrid 400 L1 rho {e['rho']:.3e} v {e['v']:.3e} P {e['P']:.3e} "
              f"blip {e['blip']:.4f}", flush=True)
    for name in ("kh_mcnally_gsph", "kh_mcnally_gsph_anrs"):
        with tempfile.TemporaryDirectory(prefix="gsph_") as folder:
            (_, cpu, _, _, updates, _), _ = run(name, folder, Ngrid=64)
            paths = snapshots(folder)
            res = khmode.analyse(paths)
            error = avs.kh_error(paths)["err_mode"]
        print(f"{name:20s} Ngrid 64 CPU {cpu:.1f} s {1e6 * cpu / updates:.2f} us/update "
              + " ".join(f"M({t:g}) {at(res, 'M', t):.4f}" for t in (0.5, 1, 1.5, 2))
              + f" error {error:.3f}", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", nargs="+", default=["tube", "stress"],
                        choices=["tube", "stress", "sedov", "kh", "cost", "solver"])
    parser.add_argument("--ngrid", type=int, nargs="+", help="Ngrid of tube, sedov, kh")
    parser.add_argument("--sedov-files", nargs="+", default=["sedov_gsph", "sedov", "sedov3"],
                        choices=["sedov_gsph", "sedov", "sedov3"],
                        help="the parameter files of the sedov part")
    args = parser.parse_args(argv)
    for part in args.part:
        print(f"== {part}", flush=True)
        if part == "tube":
            part_tube(args.ngrid or [200, 400, 800, 1600])
        elif part == "stress":
            part_stress()
        elif part == "sedov":
            part_sedov(args.ngrid or [32], args.sedov_files)
        elif part == "kh":
            part_kh(args.ngrid or [64])
        elif part == "solver":
            part_solver((args.ngrid or [32])[0])
        else:
            part_cost()
    return 0


if __name__ == "__main__":
    sys.exit(main())
