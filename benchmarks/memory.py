"""Largest resident size of a 3-D run, in bytes per particle.

    python benchmarks/memory.py [--ngrid 32 64] [--max-time 0.002] [--dt-output 0.001]
                                [--threads 1] [--options plain]

Runs sedov/sedov.param (the build of benchmarks/accuracy_vs_speed.py for that option
set) at each Ngrid to MaxTime, writing snapshots and restart files every DtOutput as a
run does, and takes the child's largest resident set size, VmHWM of /proc/self/status,
which the child reads as it exits.  (Not the ru_maxrss of getrusage or wait4: that
counts the image of this process, which the child shares until it execs Python.)
The bare interpreter is measured the same way twice: `python -c pass` and
`python -c "import numpy, sph._sph"` (the interpreter with numpy and the compiled
core loaded).  Printed per Ngrid: the max RSS, bytes per particle
over each baseline, CPU and wall seconds; and between each pair of Ngrid the slope
(RSS(N2) - RSS(N1)) / (N2 - N1), which no fixed cost enters.  Rows go to
benchmarks/results/memory.csv (replacing those of the same Ngrid, option set,
threads and MaxTime).

The 128^3 blast (2.1 million particles) to the slides' end time:

    nice -n 5 python benchmarks/memory.py --ngrid 128 --max-time 0.04 --dt-output 0.01
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

from accuracy_vs_speed import (OPTION_SETS, RESULTS, build_for, merge_csv,  # noqa: E402
                               param_values)
from sph.params import write_params  # noqa: E402

MEMORY_CSV = os.path.join(RESULTS, "memory.csv")
COLUMNS = ("options", "ngrid", "n", "threads", "max_time", "dt_output", "steps",
           "max_rss_mb", "bare_mb", "numpy_mb", "bytes_per_particle_bare",
           "bytes_per_particle_numpy", "cpu_s", "wall_s", "load_before")
BASELINES = (("bare", "pass"), ("numpy", "import numpy, sph._sph"))
# run first in the child: at its exit, write its VmHWM (kB) to the file argv[1]
REPORT_HWM = ("import atexit, sys\n"
              "def report(path=sys.argv.pop(1)):\n"
              "    hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')]\n"
              "    open(path, 'w').write(hwm[0].split()[1])\n"
              "atexit.register(report)\n")
RUN_SPH = "import runpy; runpy.run_module('sph', run_name='__main__', alter_sys=True)"


def measured(code, args, cwd, env):
    """Run `python -c code args...` after REPORT_HWM; return (max RSS in bytes, CPU
    seconds, wall seconds, stdout) of the child."""
    with tempfile.TemporaryDirectory(prefix="sphhwm_") as tmp, \
            tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        hwm = os.path.join(tmp, "hwm")
        cmd = [sys.executable, "-c", REPORT_HWM + code, hwm, *args]
        start = time.perf_counter()
        child = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=err)
        _, status, usage = os.wait4(child.pid, 0)
        wall = time.perf_counter() - start
        out.seek(0)
        err.seek(0)
        if os.waitstatus_to_exitcode(status) != 0 or not os.path.exists(hwm):
            raise RuntimeError(f"{' '.join(args)} failed in {cwd}:\n{err.read().decode()}")
        with open(hwm) as f:
            rss = int(f.read()) * 1024
        return rss, usage.ru_utime + usage.ru_stime, wall, out.read().decode()


def baselines(build, threads):
    env = build.env(OMP_NUM_THREADS=str(threads))
    with tempfile.TemporaryDirectory(prefix="sphmem_") as folder:  # not sph/ of ROOT
        return {name: measured(code, [], folder, env)[0] for name, code in BASELINES}


def measure(build, options, ngrid, max_time, dt_output, threads, base):
    params = param_values("sedov", options, ngrid)
    params.update(MaxTime=max_time, DtOutput=dt_output)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="sphmem_") as folder:
        write_params(os.path.join(folder, "run.param"), params)
        rss, cpu, wall, stdout = measured(RUN_SPH, ["run.param"], folder,
                                          build.env(OMP_NUM_THREADS=str(threads)))
    npart = int(stdout.split("sph: ")[2].split()[0])
    last = [line for line in stdout.splitlines() if line.startswith("t = ")][-1]
    row = dict(options=options, ngrid=ngrid, n=npart, threads=threads, max_time=max_time,
               dt_output=dt_output, steps=int(last.split("step")[1].split()[0]),
               max_rss_mb=rss / 1e6, bare_mb=base["bare"] / 1e6, numpy_mb=base["numpy"] / 1e6,
               bytes_per_particle_bare=(rss - base["bare"]) / npart,
               bytes_per_particle_numpy=(rss - base["numpy"]) / npart,
               cpu_s=cpu, wall_s=wall, load_before=load)
    print(f"Ngrid {ngrid:4d} N {npart:8d} steps {row['steps']:5d}  max RSS "
          f"{row['max_rss_mb']:8.1f} MB  bytes/particle over bare {row['bytes_per_particle_bare']:7.1f}, "
          f"over numpy + core {row['bytes_per_particle_numpy']:7.1f}  CPU {cpu:8.2f} s  "
          f"wall {wall:8.2f} s", flush=True)
    return row


def slopes(rows):
    for a, b in zip(rows, rows[1:]):
        slope = (b["max_rss_mb"] - a["max_rss_mb"]) * 1e6 / (b["n"] - a["n"])
        print(f"slope Ngrid {a['ngrid']} -> {b['ngrid']}: (RSS({b['ngrid']}^3) - "
              f"RSS({a['ngrid']}^3)) / (N2 - N1) = {slope:.1f} bytes per particle")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ngrid", type=int, nargs="+", default=[32, 64])
    parser.add_argument("--max-time", type=float, default=0.002)
    parser.add_argument("--dt-output", type=float, default=0.001)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--options", choices=[o for o, _ in OPTION_SETS], default="plain")
    args = parser.parse_args(argv)
    build = build_for("sedov", args.options)
    base = baselines(build, args.threads)
    print(f"baselines: python -c pass {base['bare'] / 1e6:.1f} MB, python -c \"import "
          f"numpy, sph._sph\" {base['numpy'] / 1e6:.1f} MB; {args.threads} thread(s), "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    rows = [measure(build, args.options, n, args.max_time, args.dt_output, args.threads, base)
            for n in sorted(args.ngrid)]
    slopes(rows)
    os.makedirs(RESULTS, exist_ok=True)
    merge_csv(MEMORY_CSV, rows, COLUMNS,
              key=lambda r: (r["options"], str(r["ngrid"]), str(r["threads"]), str(r["max_time"])),
              order=lambda r: (r["options"], int(r["threads"]), float(r["max_time"]), int(r["ngrid"])))
    print("wrote", MEMORY_CSV)
    return 0


if __name__ == "__main__":
    sys.exit(main())
