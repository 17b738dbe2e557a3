"""Accuracy against speed for every scene and option set.

    python benchmarks/accuracy_vs_speed.py [--scene shocktube|kh|sedov|all] [--quick]
                                           [--repeats 3] [--ngrid N ...] [--no-speedup]
                                           [--options plain GSPH ...] [--threads 1]
                                           [--max-ngrid GSPH 32 ...] [--redraw]

For each scene, each option set (plain, REDUCEVISC, REDUCEVISC + AC, REDUCEVISC + AC +
WENDLAND_C4, the first three with individual time steps, GSPH with both, plain with
individual steps and REFRESH_SLEEPERS; --options picks some)
and each Ngrid of a ladder (--max-ngrid cuts a set's ladder short), the scene's
parameter file of that option set (SCENES[scene]["files"]; a set without one is
skipped, and the output says so) is run with its own build (sph.variants) and
recorded: N, steps, particle updates, wall and CPU seconds (user + sys of the run,
median of --repeats runs, with the spread), threads, and the error against the exact
solution -- shock tube: L1 of rho, v, P over |x| <= 0.25; Sedov: binned L1 of rho, P,
v_r inside 1.2 r_s and the shock-radius error (outer half maximum); KH: McNally et al.
(2012)'s smooth state, the mean of |ln M - ln M_ref| over 0.1 <= t <= 1.5 against the
grid-code reference kh/kh_reference.txt (its finest column;
sph.khmode.reference_error).  Every file's OPT line is checked against its set's flags:
the first comment line `% build: OPT += ...`, or the slides' for their own files.
Then the 1 -> 2 thread speed-up of the plain run at one resolution per scene (1- and
2-thread runs alternating).

Writes, after every run, benchmarks/results/<scene>.csv with this invocation's rows
only (machine speed differs from day to day, so one chart holds one run's
measurements; a ladder cut short is still one run), <scene>.meta.json (date, machine,
command, threads, load averages) and the charts <scene>_error_vs_cpu.png,
<scene>_cost.png with those as a footnote (--redraw draws them again from the CSV and
meta data); and speedup.csv with speedup.png.
Timings are never part of the tests.
"""
import argparse
import csv
import os
import json
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

from sph import khmode, riemann, sedov_exact  # noqa: E402
from sph.compare import l1_1d, radial_errors, shock_radius_estimates  # noqa: E402
from sph.params import read_params, write_params  # noqa: E402
from sph.snapshot import read_snapshot  # noqa: E402
from sph.variants import built  # noqa: E402

RESULTS = os.path.join(ROOT, "benchmarks", "results")
SPEEDUP_CSV = os.path.join(RESULTS, "speedup.csv")
BUILD_FOLDER = os.path.join(ROOT, "benchmarks", ".builds")
# (name, OPT flags beyond the scene's)
OPTION_SETS = (("plain", ""), ("REDUCEVISC", " -DREDUCEVISC"),
               ("REDUCEVISC+AC", " -DREDUCEVISC -DAC"),
               # the best KH set (docs/validation.md, "McNally et al.'s smooth state")
               ("REDUCEVISC+AC+WENDLAND_C4", " -DREDUCEVISC -DAC -DWENDLAND_C4"),
               # the same runs with individual time steps (issue 15)
               ("plain IT", " -DINDIVIDUAL_TIMESTEPS"),
               ("REDUCEVISC IT", " -DREDUCEVISC -DINDIVIDUAL_TIMESTEPS"),
               ("REDUCEVISC+AC IT", " -DREDUCEVISC -DAC -DINDIVIDUAL_TIMESTEPS"),
               # Godunov SPH, with the global step and with individual time steps
               ("GSPH", " -DGSPH"), ("GSPH IT", " -DGSPH -DINDIVIDUAL_TIMESTEPS"),
               # individual steps whose sleeping neighbours are refreshed at every step
               ("plain IT+REFRESH", " -DINDIVIDUAL_TIMESTEPS -DREFRESH_SLEEPERS"),
               # the KH options of docs/validation.md ("Towards the grid code"): a
               # higher-order kernel, Cullen & Dehnen's switch, linear-exact gradients,
               # and the best combination; GSPH with Wendland C4 at Nngb 50
               ("REDUCEVISC+AC+WENDLAND_C6", " -DREDUCEVISC -DAC -DWENDLAND_C6"),
               ("CULLEN_DEHNEN", " -DCULLEN_DEHNEN"),
               ("CULLEN_DEHNEN+AC+WENDLAND_C4", " -DCULLEN_DEHNEN -DAC -DWENDLAND_C4"),
               ("REDUCEVISC+AC+WENDLAND_C4+IAD", " -DREDUCEVISC -DAC -DWENDLAND_C4 -DIAD"),
               ("CULLEN_DEHNEN+WENDLAND_C4+IAD", " -DCULLEN_DEHNEN -DWENDLAND_C4 -DIAD"),
               ("CULLEN_DEHNEN+WENDLAND_C6+IAD", " -DCULLEN_DEHNEN -DWENDLAND_C6 -DIAD"),
               ("GSPH+WENDLAND_C4", " -DGSPH -DWENDLAND_C4"))
OPTION_NAMES = [name for name, _ in OPTION_SETS]
# one colour per set of flags, shared by a set and its individual-step twin
BASE_NAMES = [name for name in OPTION_NAMES if not name.endswith(" IT")]
# The slides' own parameter files carry no build line (DESIGN, "Parameter files"):
# their OPT lines are the slides'.
SLIDES_OPT = {"shocktube": "-DONE_D_SHOCKTUBE",
              "shock_variable_alpha": "-DONE_D_SHOCKTUBE -DREDUCEVISC",
              "shock_ac": "-DONE_D_SHOCKTUBE -DREDUCEVISC -DAC",
              "kh": "-DTWO_D_KH", "kh2": "-DTWO_D_KH -DREDUCEVISC",
              "kh3": "-DTWO_D_KH -DREDUCEVISC -DAC",
              "sedov": "-DTHREE_D_SEDOV", "sedov2": "-DTHREE_D_SEDOV -DREDUCEVISC",
              "sedov3": "-DTHREE_D_SEDOV -DREDUCEVISC -DAC"}

SCENES = {
    "shocktube": dict(flag="ONE_D_SHOCKTUBE", folder="shocktube",
                      files={"plain": "shocktube", "REDUCEVISC": "shock_variable_alpha",
                             "REDUCEVISC+AC": "shock_ac", "plain IT": "shocktube_it",
                             "REDUCEVISC IT": "shock_variable_alpha_it",
                             "REDUCEVISC+AC IT": "shock_ac_it", "GSPH": "shock_gsph",
                             "GSPH IT": "shock_gsph_it", "CULLEN_DEHNEN": "shock_cd"},
                      ladder=(96, 200, 400, 800, 1600, 3200, 4000), quick=(96, 400, 1600),
                      # Ngrid 16000 is 10000 particles: more than PARALLEL_MIN, below
                      # which every loop runs serially
                      speedup=(16000, {}), changes={}),
    # KH: McNally's smooth state, whose mode converges (the slides' sharp one seeds its
    # own billows at every resolution); outputs every 0.05, as the reference's
    "kh": dict(flag="TWO_D_KH", folder="kh",
               files={"plain": "kh_mcnally", "REDUCEVISC": "kh_mcnally2",
                      "REDUCEVISC+AC": "kh_mcnally3",
                      "REDUCEVISC+AC+WENDLAND_C4": "kh_mcnally_wendland",
                      "plain IT": "kh_mcnally_it", "REDUCEVISC IT": "kh_mcnally2_it",
                      "REDUCEVISC+AC IT": "kh_mcnally3_it", "GSPH": "kh_mcnally_gsph",
                      "GSPH IT": "kh_mcnally_gsph_it",
                      "REDUCEVISC+AC+WENDLAND_C6": "kh_mcnally_c6",
                      "CULLEN_DEHNEN+AC+WENDLAND_C4": "kh_mcnally_cd",
                      "REDUCEVISC+AC+WENDLAND_C4+IAD": "kh_mcnally_iad",
                      "CULLEN_DEHNEN+WENDLAND_C4+IAD": "kh_mcnally_cd_iad",
                      "CULLEN_DEHNEN+WENDLAND_C6+IAD": "kh_mcnally_best",
                      "GSPH+WENDLAND_C4": "kh_mcnally_gsph_wendland"},
               ladder=(32, 48, 64, 96, 128), quick=(32, 64), speedup=(128, {}),
               changes=dict(MaxTime=1.5, DtOutput=0.05)),
    "sedov": dict(flag="THREE_D_SEDOV", folder="sedov",
                  files={"plain": "sedov", "REDUCEVISC": "sedov2", "REDUCEVISC+AC": "sedov3",
                         "plain IT": "sedov_it", "REDUCEVISC IT": "sedov2_it",
                         "REDUCEVISC+AC IT": "sedov3_it", "GSPH": "sedov_gsph",
                         "GSPH IT": "sedov_gsph_it", "plain IT+REFRESH": "sedov_it_refresh"},
                  ladder=(16, 24, 32, 48, 64), quick=(16, 24), changes={},
                  # the speed-up run stops at t = 0.01: a quarter of the blast, a third of
                  # the steps of the full run, so that 1-thread runs at 64^3 stay short
                  speedup=(64, dict(MaxTime=0.01, DtOutput=0.01))),
}
KH_REFERENCE = os.path.join(ROOT, "kh", "kh_reference.txt")
# the error of a scene's chart (and of benchmarks/which_build.py): CSV column, label
ERROR_MEASURES = {"shocktube": ("err_rho", "L1(rho), |x| <= 0.25"),
                  "sedov": ("err_rho", "binned L1(rho) inside 1.2 r_s"),
                  "kh": ("err_mode", "mean |ln M - ln M_ref|, 0.1 <= t <= 1.5")}
COLUMNS = ("scene", "options", "ngrid", "n", "steps", "updates", "threads", "repeats",
           "wall_s", "wall_min", "wall_max", "cpu_s", "cpu_min", "cpu_max",
           "updates_per_cpu_s", "err_rho", "err_v", "err_P", "err_rshock", "err_rpeak",
           "peak_ratio", "err_mode", "energy_drift")


def option_set_flags(name):
    return dict(OPTION_SETS)[name]


def opt_line(scene, name):
    """The OPT flags that the scene's parameter file `name` names: its first comment
    line `% build: OPT += -D... (why)`, or the slides' for their own files."""
    with open(os.path.join(ROOT, SCENES[scene]["folder"], name + ".param")) as f:
        first = f.readline()
    if first.startswith("% build:"):
        return " ".join(w for w in first.split("(")[0].split() if w.startswith("-D"))
    if name in SLIDES_OPT:
        return SLIDES_OPT[name]
    raise ValueError(f"{SCENES[scene]['folder']}/{name}.param names no OPT line")


def parameter_file(scene, options):
    """The name of the scene's parameter file for the option set (None if it has
    none), checked to name exactly the set's OPT flags."""
    name = SCENES[scene]["files"].get(options)
    if name is None:
        return None
    wanted = set(f"-D{SCENES[scene]['flag']}{option_set_flags(options)}".split())
    if set(opt_line(scene, name).split()) != wanted:
        raise ValueError(f"{name}.param names '{opt_line(scene, name)}', "
                         f"not the flags of {options}")
    return name


def build_for(scene, options):
    opt = f"-D{SCENES[scene]['flag']}{option_set_flags(options)} -DOMP=2"
    return built(opt, base=BUILD_FOLDER)


def param_values(scene, options, ngrid, name=None):
    """The scene's parameter file for the option set (or the file `name` of the scene's
    folder), with the benchmark's changes."""
    spec = SCENES[scene]
    name = name or parameter_file(scene, options)
    opts = {spec["flag"]} | set(option_set_flags(options).replace("-D", "").split())
    params = read_params(os.path.join(ROOT, spec["folder"], name + ".param"), opts)
    params.update(spec["changes"], Ngrid=ngrid, OutputFileBase="run")
    return params


def timed_run(build, folder, threads):
    """Run once; return (wall s, CPU s, steps, particles, particle updates, largest
    resident size in bytes), CPU and size of this run's process alone (os.wait4)."""
    env = build.env(OMP_NUM_THREADS=str(threads))
    out, err = (os.path.join(folder, name) for name in ("stdout.txt", "stderr.txt"))
    start = time.perf_counter()
    with open(out, "w") as fo, open(err, "w") as fe:
        proc = subprocess.Popen([sys.executable, "-m", "sph", "run.param"], cwd=folder,
                                env=env, stdout=fo, stderr=fe)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - start
    with open(out) as fo, open(err) as fe:
        stdout, stderr = fo.read(), fe.read()
    if proc.returncode != 0:
        raise RuntimeError(f"run failed in {folder}:\n{stderr}")
    cpu = usage.ru_utime + usage.ru_stime
    last = [line for line in stdout.splitlines() if line.startswith("t = ")][-1]
    steps = int(last.split("step")[1].split()[0])
    npart = int(stdout.split("sph: ")[2].split()[0])
    # individual time steps print the updates; with the global step every step
    # updates every particle (the forces at the start are not counted in either)
    updates = (int(last.split("updates")[1].split()[0]) if "updates" in last
               else npart * steps)
    return wall, cpu, steps, npart, updates, usage.ru_maxrss * 1024


def errors(scene, folder, params):
    """Error measures of the run in `folder` against the exact solution."""
    last = len([f for f in os.listdir(folder) if f.startswith("run_") and f[4:-4].isdigit()]) - 1
    cols = read_snapshot(os.path.join(folder, f"run_{last}.txt"))[1]
    if scene == "shocktube":
        st = riemann.SHOCKTUBE
        x = np.linspace(-0.5, 0.5, 20001)
        rho, v, p = riemann.sample(x, 0.1, st["left"], st["right"], st["gamma"])
        err = l1_1d(cols, {"x": x, "rho": rho, "v": v, "P": p})
        return dict(err_rho=err["rho"], err_v=err["v"], err_P=err["P"])
    if scene == "sedov":
        r_s = sedov_exact.shock_radius(0.04, E=1.0, rho0=1.0, gamma=params["Gamma"], dim=3)
        r = np.linspace(1e-4, 0.5, 4001)
        rho, vr, p = sedov_exact.profile(r, 0.04, E=1.0, rho0=1.0, gamma=params["Gamma"], dim=3)
        err = radial_errors(cols, {"r": r, "rho": rho, "vr": vr, "P": p}, r_s, nbins=24)
        est = shock_radius_estimates(cols["r"], cols["rho"])
        return dict(err_rho=err["rho"], err_v=err["vr"], err_P=err["P"],
                    err_rshock=est["half_max"] / r_s - 1.0,
                    err_rpeak=est["peak"] / r_s - 1.0, peak_ratio=est["peak_rho"] / rho.max())
    return kh_error([os.path.join(folder, f"run_{k}.txt") for k in range(last + 1)])


def kh_error(paths):
    """The KH error of a run's snapshots: khmode.reference_error of its M(t) against
    the finest resolution of the grid-code reference (what `python -m sph.khmode
    --reference` prints and plots)."""
    t, amp = khmode.amplitude_series(paths)
    t_ref, m_ref = khmode.reference_curve(khmode.read_reference(KH_REFERENCE))
    return dict(err_mode=khmode.reference_error(t, amp, t_ref, m_ref))


def measure(scene, options, ngrid, repeats, threads=2):
    build = build_for(scene, options)
    params = param_values(scene, options, ngrid)
    walls, cpus = [], []
    with tempfile.TemporaryDirectory(prefix="sphbench_") as folder:
        write_params(os.path.join(folder, "run.param"), params)
        for _ in range(repeats):
            wall, cpu, steps, npart, updates, _ = timed_run(build, folder, threads)
            walls.append(wall)
            cpus.append(cpu)
        log = np.loadtxt(os.path.join(folder, "run_conservation.txt"), ndmin=2)
        row = dict(scene=scene, options=options, ngrid=ngrid, n=npart, steps=steps,
                   updates=updates, threads=threads, repeats=repeats,
                   energy_drift=log[-1, -1],
                   wall_s=statistics.median(walls), wall_min=min(walls), wall_max=max(walls),
                   cpu_s=statistics.median(cpus), cpu_min=min(cpus), cpu_max=max(cpus))
        row["updates_per_cpu_s"] = row["updates"] / row["cpu_s"]
        row.update(errors(scene, folder, params))
    spread = f"{row['wall_min']:.2f}..{row['wall_max']:.2f}"
    print(f"{scene:9s} {options:13s} Ngrid {ngrid:5d} N {row['n']:7d} steps {steps:6d} "
          f"threads {threads} wall {row['wall_s']:8.2f} s ({spread}) CPU {row['cpu_s']:8.2f} s "
          f"{row['updates_per_cpu_s']:.3g} updates/CPU-s "
          + " ".join(f"{k}={row[k]:.3g}" for k in COLUMNS
                     if k.startswith(("err_", "peak_")) and k in row),
          flush=True)
    return row


def read_csv(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def merge_csv(path, rows, columns, key, order):
    """The rows of the CSV at `path` with those of the same key(row) replaced by
    `rows`, sorted by order(row); written back, and returned all as text, as the
    charts read them.  Columns of the file that `columns` no longer has (a former
    error measure) are kept, empty in the new rows."""
    old = read_csv(path)
    columns = tuple(columns) + tuple(k for k in (old[0] if old else {}) if k not in columns)
    new_keys = {key(r) for r in rows}
    merged = [r for r in old if key(r) not in new_keys] + rows
    merged = sorted(({k: str(r.get(k, "")) for k in columns} for r in merged), key=order)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(merged)
    return merged


def write_ladder(scene, rows):
    """This run's rows, and nothing else, as the scene's CSV; returned as text, as the
    charts read them."""
    text = [{k: str(r.get(k, "")) for k in COLUMNS} for r in rows]
    with open(os.path.join(RESULTS, f"{scene}.csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(text)
    return text


def cpu_model():
    with open("/proc/cpuinfo") as f:
        names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
    return names[0] if names else platform.processor() or platform.machine()


def run_meta(args, argv):
    """What a run's numbers depend on besides the code: date, machine, command."""
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    return dict(started=time.strftime("%Y-%m-%d %H:%M:%S %Z"), cpu=cpu_model(),
                cores=os.cpu_count(), threads=args.threads, repeats=args.repeats,
                command=shlex.join(["python", "benchmarks/accuracy_vs_speed.py", *argv]),
                commit=commit, load_before=os.getloadavg()[0], failed=[], skipped=[])


def write_meta(scene, meta):
    """The run's meta data beside the CSV, with the time and load of this write."""
    meta.update(written=time.strftime("%Y-%m-%d %H:%M:%S %Z"), load_after=os.getloadavg()[0])
    path = os.path.join(RESULTS, f"{scene}.meta.json")
    with open(path, "w") as f:
        json.dump(meta, f, indent=1)
    return path


def footnote(meta):
    return (f"{meta['started']} to {meta['written'][11:]}, {meta['cores']} cores "
            f"{meta['cpu']}, {meta['threads']} thread(s), {meta['repeats']} repeat(s), "
            f"load {meta['load_before']:.2f} before, {meta['load_after']:.2f} at the end\n"
            + textwrap.fill(f"{meta['command']} (commit {meta['commit']})", 150))


def as_float(row, key):
    try:
        return float(row[key])
    except (KeyError, TypeError, ValueError):
        return float("nan")


def label_ticks(axis, limits):
    """Plain numbers (0.3, 20) on a log axis; of the minor ticks all labelled on an
    axis shorter than a decade (with ticks at 1.2, 1.5 and 2.5 too), 2 and 5 on one up
    to three decades, none beyond, so that labels never overlap."""
    decades = np.log10(limits[1] / limits[0])
    if decades < 1:
        axis.set_minor_locator(matplotlib.ticker.LogLocator(
            subs=(1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 7, 8, 9)))
    shown = (2, 5) if decades < 3 else ()

    def minor(v, _):
        coeff = v / 10 ** np.floor(np.log10(v) + 1e-9)
        return f"{v:g}" if decades < 1 or round(coeff) in shown else ""
    axis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(matplotlib.ticker.FuncFormatter(minor))


def chart_lines(rows, x, y, xlabel, ylabel, title, out, meta, label_points=False, levels=()):
    """A log-log chart with one line per option set of one run's rows, the run's date,
    machine and command as its footnote; x and y map a row to a number; levels are
    (y, label) drawn across the chart."""
    fig, ax = plt.subplots(figsize=(8.5, 5), layout="constrained")
    for k, (level, label) in enumerate(levels):
        ax.axhline(level, color="0.4", linestyle=(0, (1, 2 + 2 * k)), linewidth=1, label=label)
    for name in OPTION_NAMES:
        pts = [r for r in rows if r["options"] == name]
        if not pts:
            continue
        xs, ys = np.array([x(r) for r in pts]), np.array([y(r) for r in pts])
        # the individual-step set beside its global-step twin: same colour, dashed
        # the dark shades of tab20 first, then the light ones
        index = 2 * BASE_NAMES.index(name.removesuffix(' IT'))
        colour = plt.cm.tab20(index % 20 + index // 20)
        ax.loglog(xs, ys, "o--" if name.endswith(" IT") else "o-", color=colour, label=name)
        for r, xv, yv in zip(pts, xs, ys) if label_points else ():
            ax.annotate(r["ngrid"], (xv, yv), textcoords="offset points", xytext=(4, 4),
                        fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="major", alpha=0.3)
    label_ticks(ax.xaxis, ax.get_xlim())
    label_ticks(ax.yaxis, ax.get_ylim())
    # outside the axes, so that it never covers a point
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.supxlabel(footnote(meta), fontsize=7, x=0.01, ha="left", color="0.3")
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def chart_error(scene, rows, meta):
    key, label = ERROR_MEASURES[scene]
    return chart_lines(rows, lambda r: as_float(r, "cpu_s"), lambda r: abs(as_float(r, key)),
                       f"CPU seconds (user + sys, {meta['threads']} thread(s))", label,
                       f"{scene}: error against cost (points labelled by Ngrid)",
                       os.path.join(RESULTS, f"{scene}_error_vs_cpu.png"), meta,
                       label_points=True, levels=grid_code_levels() if scene == "kh" else ())


def grid_code_levels():
    """The KH error of the grid code's coarser columns of kh/kh_reference.txt against
    its finest, as the SPH runs' error is measured: the accuracy of PyClaw at those
    resolutions (its CPU seconds are not of this run: docs/validation.md)."""
    ref = khmode.read_reference(KH_REFERENCE)
    t_ref, m_ref = khmode.reference_curve(ref)
    return [(khmode.reference_error(ref["t"], ref["M"][n], t_ref, m_ref),
             f"PyClaw {n}^2 (kh_reference.txt)") for n in sorted(ref["M"])[:-1]]


def chart_cost(scene, rows, meta):
    return chart_lines(rows, lambda r: as_float(r, "n"),
                       lambda r: 1e6 / as_float(r, "updates_per_cpu_s"),
                       "particles N", "CPU microseconds per particle update",
                       f"{scene}: cost per particle update",
                       os.path.join(RESULTS, f"{scene}_cost.png"), meta)


SPEEDUP_COLUMNS = ("scene", "ngrid", "n", "steps", "max_time", "repeats", "wall_1", "wall_2",
                   "cpu_1", "cpu_2", "speedup", "speedup_min", "speedup_max", "load_before")


def measure_speedup(scene, repeats):
    """Wall time of the plain run on 1 and on 2 threads, alternating, `repeats` each;
    the speed-up is the ratio of the medians, its spread that of the pairs."""
    ngrid, changes = SCENES[scene]["speedup"]
    build = build_for(scene, "plain")
    params = param_values(scene, "plain", ngrid)
    params.update(changes)
    load = os.getloadavg()[0]
    runs = {1: [], 2: []}
    with tempfile.TemporaryDirectory(prefix="sphspeedup_") as folder:
        write_params(os.path.join(folder, "run.param"), params)
        for _ in range(repeats):
            for threads in (1, 2):
                runs[threads].append(timed_run(build, folder, threads))
    wall = {k: [r[0] for r in v] for k, v in runs.items()}
    cpu = {k: [r[1] for r in v] for k, v in runs.items()}
    pairs = [w1 / w2 for w1, w2 in zip(wall[1], wall[2])]
    row = dict(scene=scene, ngrid=ngrid, n=runs[1][0][3], steps=runs[1][0][2],
               max_time=params["MaxTime"], repeats=repeats,
               wall_1=statistics.median(wall[1]), wall_2=statistics.median(wall[2]),
               cpu_1=statistics.median(cpu[1]), cpu_2=statistics.median(cpu[2]),
               speedup=statistics.median(wall[1]) / statistics.median(wall[2]),
               speedup_min=min(pairs), speedup_max=max(pairs), load_before=load)
    print(f"{scene:9s} speed-up at Ngrid {ngrid} (t = {row['max_time']}): wall "
          f"{row['wall_1']:.2f} s on 1 thread, {row['wall_2']:.2f} s on 2: "
          f"{row['speedup']:.2f} (pairs {row['speedup_min']:.2f}..{row['speedup_max']:.2f}), "
          f"load average before {load:.2f}", flush=True)
    return row


def merge_speedup(row):
    return merge_csv(SPEEDUP_CSV, [row], SPEEDUP_COLUMNS, key=lambda r: r["scene"],
                     order=lambda r: list(SCENES).index(r["scene"]))


def chart_speedup(rows):
    if not rows:
        return None
    labels = [f"{r['scene']}\nNgrid {r['ngrid']}" for r in rows]
    values = [float(r["speedup"]) for r in rows]
    spread = np.array([[v - float(r["speedup_min"]), float(r["speedup_max"]) - v]
                       for r, v in zip(rows, values)]).T
    fig, ax = plt.subplots(figsize=(5, 3.5), layout="constrained")
    ax.bar(labels, values, color="C0", yerr=spread, capsize=4)
    ax.axhline(2.0, color="k", ls=":", lw=1)
    ax.set_ylabel("wall time, 1 thread / 2 threads")
    ax.set_title("OpenMP speed-up, plain runs")
    out = os.path.join(RESULTS, "speedup.png")
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def planned_runs(scene, ladder, options, max_ngrid):
    """(Ngrid, option set) in the order run: Ngrid by Ngrid, so that a run stopped
    early has every set's cheap end; sets without a parameter file are left out."""
    sets = [o for o in options if parameter_file(scene, o) is not None]
    return [(n, o) for n in sorted(ladder) for o in sets if n <= max_ngrid.get(o, n)]


def run_scene(scene, ladder, args, meta):
    """Run the scene's ladder, rewriting its CSV, meta data and charts after each run."""
    skipped = [o for o in args.options if parameter_file(scene, o) is None]
    meta["skipped"] = [f"{o}: no parameter file in {SCENES[scene]['folder']}/" for o in skipped]
    for note in meta["skipped"]:
        print(f"{scene}: skipped {note}", flush=True)
    rows = []
    for ngrid, options in planned_runs(scene, ladder, args.options, dict(args.max_ngrid)):
        try:
            rows.append(measure(scene, options, ngrid, meta["repeats"], args.threads))
        except RuntimeError as exc:  # a failed run is reported, the ladder goes on
            print(f"{scene} {options} Ngrid {ngrid} FAILED: {exc}", flush=True)
            meta["failed"].append(f"{options} Ngrid {ngrid}")
        text = write_ladder(scene, rows)
        write_meta(scene, meta)
        chart_error(scene, text, meta)
        chart_cost(scene, text, meta)
    print("wrote", os.path.join(RESULTS, f"{scene}.csv"), "and its meta data and charts")


def redraw(scenes):
    """The charts of the scenes' last runs again (after a change of the charts)."""
    for scene in scenes:
        with open(os.path.join(RESULTS, f"{scene}.meta.json")) as f:
            meta = json.load(f)
        rows = read_csv(os.path.join(RESULTS, f"{scene}.csv"))
        print("wrote", chart_error(scene, rows, meta), chart_cost(scene, rows, meta))
    return 0


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", choices=list(SCENES) + ["all"], default="all")
    parser.add_argument("--quick", action="store_true", help="short ladders, 1 repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ngrid", type=int, nargs="+", help="override the ladder")
    parser.add_argument("--options", nargs="+", choices=OPTION_NAMES, default=OPTION_NAMES)
    parser.add_argument("--max-ngrid", nargs=2, action="append", default=[],
                        metavar=("SET", "NGRID"), type=str,
                        help="the largest Ngrid of an option set (repeatable)")
    parser.add_argument("--no-speedup", action="store_true")
    parser.add_argument("--redraw", action="store_true", help="only redraw the scenes' "
                        "charts from their CSV and meta data, as a run wrote them")
    parser.add_argument("--threads", type=int, default=2,
                        help="threads of the ladder runs (the speed-up runs use 1 and 2)")
    args = parser.parse_args(argv)
    args.max_ngrid = [(o, int(n)) for o, n in args.max_ngrid]
    if unknown := {o for o, _ in args.max_ngrid} - set(OPTION_NAMES):
        parser.error(f"--max-ngrid: unknown option sets {sorted(unknown)}")
    if args.quick:
        args.repeats = 1
    os.makedirs(RESULTS, exist_ok=True)
    scenes = list(SCENES) if args.scene == "all" else [args.scene]
    if args.redraw:
        return redraw(scenes)
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, "
          f"load average before {os.getloadavg()[0]:.2f}", flush=True)
    for scene in scenes:
        spec = SCENES[scene]
        ladder = args.ngrid or (spec["quick"] if args.quick else spec["ladder"])
        run_scene(scene, ladder, args, run_meta(args, argv))
        if not args.no_speedup and not args.quick:
            merge_speedup(measure_speedup(scene, args.repeats))
            print("wrote", SPEEDUP_CSV)
    if not args.no_speedup:
        out = chart_speedup(read_csv(SPEEDUP_CSV))
        if out:
            print("wrote", out)
    print(f"load average after {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
