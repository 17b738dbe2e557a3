"""Individual time steps against the global step.

    python benchmarks/timesteps.py [--part sedov scaling tube kh big] [--repeats 3]
                                   [--big-repeats 1] [--big-threads 1] [--big-sets ...]
                                   [--sets plain REDUCEVISC ...]
                                   [--sedov-ngrid 32 64] [--scaling-ngrid 16 24 ...]

Every run is the slides' parameter file (sph.variants builds, the CLI as a user runs
it, snapshots included), on 1 thread, and is measured as a whole process: CPU seconds
(user + sys, median of --repeats runs), particle updates, largest resident size.

- sedov: sedov, sedov2, sedov3, sedov_gsph (--sets) at Ngrid 32 and 64, global step
  and individual steps (plain SPH also with -DREFRESH_SLEEPERS): steps, updates, CPU,
  shock radius (peak bin, outer half maximum), binned peak over the exact 4, binned
  L1 of rho, P, v_r inside 1.2 r_s, energy drift.
- scaling: Sedov, plain and GSPH, at Ngrid 16, 24, 32, 48, 64, 96 in both modes (the
  global step to 64, its GSPH to 48): CPU seconds and updates against N, with the
  fitted log-log slopes (chart timesteps_scaling.png).
- tube, kh: the shock tube (Ngrid 400 and 4000) and the slides' KH (Ngrid 64 and 128,
  to t = 2) in both modes: CPU, L1 errors, the mode amplitude M(t).
- big: Sedov 128^3 (2.1 million particles) to t = 0.04 with individual steps, without
  and with -DREFRESH_SLEEPERS: time, memory, energy.

Writes benchmarks/results/timesteps.csv (rows of the same part, options and Ngrid are
replaced) and the charts.  Runs at 96^3 and 128^3 (and the global step at 64^3) take
one repeat unless --big-repeats says otherwise: the global step's 96^3 run alone takes
about half an hour of CPU.
"""
import argparse
import os
import statistics
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import accuracy_vs_speed as bench  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen by bench)

from sph import khmode  # noqa: E402
from sph.params import write_params  # noqa: E402
from sph.snapshot import read_snapshot  # noqa: E402

CSV = os.path.join(bench.RESULTS, "timesteps.csv")
COLUMNS = ("part",) + bench.COLUMNS + ("max_rss_mb", "mode_1", "mode_2")
PAIRS = (("plain", "plain IT"), ("REDUCEVISC", "REDUCEVISC IT"),
         ("REDUCEVISC+AC", "REDUCEVISC+AC IT"), ("GSPH", "GSPH IT"))
SCALING_NGRID = (16, 24, 32, 48, 64, 96)
# plain SPH and GSPH in both step modes; the global step stops at 64^3 (its 96^3 run
# would take half an hour), its GSPH, 3-4 times the cost of plain per update, at 48^3
SCALING_SETS = PAIRS[0] + PAIRS[-1]
SCALING_MAX = {"plain": 64, "GSPH": 48}
# individual steps with the sleeping neighbours refreshed (-DREFRESH_SLEEPERS), beside
# plain SPH's pair in the sedov and big parts
REFRESHED = "plain IT+REFRESH"
BIG_NGRID = 64  # from here on one repeat (--big-repeats)


def individual(options):
    """Whether an option set has individual time steps ("plain IT", "plain IT+REFRESH")."""
    return " IT" in options


def run(part, scene, options, ngrid, repeats, name=None, changes=None, threads=1):
    """One row: the run `repeats` times on `threads` threads, medians, and its errors;
    `name` another parameter file of the scene than the benchmark's, `changes` to it."""
    build = bench.build_for(scene, options)
    params = bench.param_values(scene, options, ngrid, name)
    params.update(changes or {})
    walls, cpus, sizes = [], [], []
    with tempfile.TemporaryDirectory(prefix="sphsteps_") as folder:
        write_params(os.path.join(folder, "run.param"), params)
        for _ in range(repeats):
            wall, cpu, steps, npart, updates, rss = bench.timed_run(build, folder, threads)
            walls.append(wall)
            cpus.append(cpu)
            sizes.append(rss)
        log = np.loadtxt(os.path.join(folder, "run_conservation.txt"), ndmin=2)
        row = dict(part=part, scene=scene, options=options, ngrid=ngrid, n=npart,
                   steps=steps, updates=updates, threads=threads, repeats=repeats,
                   wall_s=statistics.median(walls), wall_min=min(walls),
                   wall_max=max(walls), cpu_s=statistics.median(cpus), cpu_min=min(cpus),
                   cpu_max=max(cpus), max_rss_mb=max(sizes) / 1e6, energy_drift=log[-1, -1])
        row["updates_per_cpu_s"] = updates / row["cpu_s"]
        if scene == "kh":
            row.update(mode_amplitudes(folder, params))
        else:
            row.update(bench.errors(scene, folder, params))
    print(f"{part:8s} {scene:9s} {options:17s} Ngrid {ngrid:4d} N {npart:8d} steps "
          f"{steps:5d} updates {updates:.3g} CPU {row['cpu_s']:8.2f} s "
          f"({row['cpu_min']:.2f}..{row['cpu_max']:.2f}) RSS {row['max_rss_mb']:.0f} MB "
          f"dE {row['energy_drift']:+.2e} "
          + " ".join(f"{k}={row[k]:.4g}" for k in COLUMNS
                     if k.startswith(("err_", "peak_", "mode_")) and k in row), flush=True)
    return row


def mode_amplitudes(folder, params):
    """The slides' KH: M at t = 1 and 2 (outputs every DtOutput)."""
    out = {}
    for t in (1, 2):
        k = int(round(t / params["DtOutput"]))
        path = os.path.join(folder, f"run_{k}.txt")
        if os.path.exists(path):
            out[f"mode_{t}"] = khmode.mode_amplitude(read_snapshot(path)[1])
    return out


def part_sedov(args):
    rows = []
    for ngrid in args.sedov_ngrid:
        for pair in (p for p in PAIRS if p[0] in args.sets):
            for options in pair + ((REFRESHED,) if pair == PAIRS[0] else ()):
                big = ngrid >= BIG_NGRID and not individual(options)
                rows.append(run("sedov", "sedov", options, ngrid,
                                args.big_repeats if big else args.repeats))
    return rows


def part_scaling(args):
    rows = []
    for ngrid in args.scaling_ngrid:
        for options in SCALING_SETS:
            if ngrid > SCALING_MAX.get(options, ngrid):
                continue
            big = ngrid > BIG_NGRID or (ngrid == BIG_NGRID and not individual(options))
            rows.append(run("scaling", "sedov", options, ngrid,
                            args.big_repeats if big else args.repeats))
    return rows


def part_tube(args):
    return [run("tube", "shocktube", options, ngrid, args.repeats)
            for ngrid in (400, 4000) for options in PAIRS[0]]


def part_kh(args):
    """The slides' kh.param, to its MaxTime (2); outputs every 0.05 as the benchmark's."""
    return [run("kh", "kh", options, ngrid, args.repeats, name="kh", changes=dict(MaxTime=2.0))
            for ngrid in (64, 128) for options in PAIRS[0]]


def part_big(args):
    return [run("big", "sedov", options, 128, args.big_repeats, threads=args.big_threads)
            for options in args.big_sets]


PARTS = {"sedov": part_sedov, "scaling": part_scaling, "tube": part_tube, "kh": part_kh,
         "big": part_big}


def slope(rows, options, key):
    """The log-log slope of `key` against N over the rows of an option set."""
    pts = sorted((float(r["n"]), float(r[key])) for r in rows if r["options"] == options)
    if len(pts) < 2:
        return float("nan")
    n, y = np.log(np.array(pts)).T
    return float(np.polyfit(n, y, 1)[0])


def chart_scaling(rows):
    rows = [r for r in rows if r["part"] == "scaling"]
    if not rows:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for ax, key, label in zip(axes, ("cpu_s", "updates"),
                              ("CPU seconds (1 thread, whole process)", "particle updates")):
        for k, options in enumerate(SCALING_SETS):
            pts = sorted((float(r["n"]), float(r[key])) for r in rows
                         if r["options"] == options)
            if not pts:
                continue
            n, y = np.array(pts).T
            mode = "individual steps" if individual(options) else "global step"
            scheme = "GSPH" if options.startswith("GSPH") else "SPH"
            ax.loglog(n, y, "o-" if scheme == "SPH" else "s--", color=f"C{k}",
                      label=f"{scheme}, {mode}: slope {slope(rows, options, key):.2f}")
        ax.set_xlabel("particles N (Sedov, Ngrid^3)")
        ax.set_ylabel(label)
        ax.legend()
    fig.suptitle("Sedov blast to t = 0.04: cost against N")
    out = os.path.join(bench.RESULTS, "timesteps_scaling.png")
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", nargs="+", choices=list(PARTS), default=list(PARTS))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--big-repeats", type=int, default=1)
    parser.add_argument("--big-threads", type=int, default=1,
                        help="threads of the 128^3 run (the other parts run on 1)")
    parser.add_argument("--big-sets", nargs="+", choices=["plain IT", REFRESHED],
                        default=["plain IT", REFRESHED], help="the option sets of the big part")
    parser.add_argument("--sets", nargs="+", choices=[p[0] for p in PAIRS],
                        default=[p[0] for p in PAIRS],
                        help="the option sets of the sedov part (each with and without IT)")
    parser.add_argument("--sedov-ngrid", nargs="+", type=int, default=[32, 64])
    parser.add_argument("--scaling-ngrid", nargs="+", type=int, default=list(SCALING_NGRID))
    args = parser.parse_args(argv)
    os.makedirs(bench.RESULTS, exist_ok=True)
    print(f"load average before {os.getloadavg()[0]:.2f}", flush=True)
    for part in args.part:
        bench.merge_csv(CSV, PARTS[part](args), COLUMNS,
                        key=lambda r: (r["part"], r["options"], str(r["ngrid"])),
                        order=lambda r: (list(PARTS).index(r["part"]), r["options"],
                                         int(r["ngrid"])))
    out = chart_scaling(bench.read_csv(CSV))
    if out:
        print("wrote", out)
    print(f"load average after {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
