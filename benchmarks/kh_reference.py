"""The Kelvin-Helmholtz reference M(t) from an established grid code (PyClaw).

    python benchmarks/kh_reference.py [--state mcnally|sharp] [--resolutions 256 512]
                                      [--out kh/kh_reference.txt]

(PyClaw is not a dependency of sph: `pip install clawpack` into a venv of its own,
with gfortran installed; `make kh-reference` runs the two commands below in it.)

Solves the Euler equations (gamma = 5/3) in the periodic unit box with PyClaw's
classic wave-propagation solver (LeVeque 2002): unsplit (dimensional_split False,
transverse_waves 2), the Roe solver euler_4wave_2D, the MC limiter, second order,
Courant number 0.8.  The cells start from the point values at their centres of

  mcnally: McNally, Lyra & Passy 2012 (ApJS 201, 18), section 3: rho and vx on
           smooth ramps of width Delta = 0.025 between rho = 1, vx = 0.5 and
           rho = 2, vx = -0.5, vy = 0.01 sin(4 pi x), P = 2.5;
  sharp:   the slides' state (DESIGN.md "Scenes", sph.ics.sharp_kelvin_helmholtz):
           rho = 2, vx = 0.5 for |y - 1/2| < 1/4, rho = 1, vx = -0.5 outside,
           vy = 0.025 sin(4 pi x) times Gaussians of width 0.05/sqrt(2) at y = 1/4,
           3/4, P = 2.5.

and records the McNally mode amplitude M every 0.05 up to t = 2 (mcnally) or 1.5
(sharp), computed by sph.khmode.mode_amplitude on the cells: the cell centres in
place of the particle positions and the cell area dx dy in place of m / rho.  The
states are written here, not taken from sph.ics, so that the reference does not
depend on the code it checks (tests/test_kh.py compares the two).

Output: a text table (t, then M at each resolution) whose header names the code, its
version, the solver, limiter, Courant number, state, resolutions and this command;
sph.khmode.read_reference reads it.  The file for the McNally state is
kh/kh_reference.txt, for the sharp state kh/kh_reference_sharp.txt.
"""
import argparse
import os
import resource
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from sph import khmode  # noqa: E402  (pure Python: no compiled code)
from sph.snapshot import write_table  # noqa: E402

GAMMA = 5.0 / 3.0
PRESSURE = 2.5
CFL = 0.8
DT_OUTPUT = 0.05
MAX_TIME = {"mcnally": 2.0, "sharp": 1.5}
OUT = {"mcnally": os.path.join(ROOT, "kh", "kh_reference.txt"),
       "sharp": os.path.join(ROOT, "kh", "kh_reference_sharp.txt")}
DESCRIPTION = {
    "mcnally": "McNally et al. 2012 smooth state: Delta 0.025, rho 1 / 2, vx 0.5 / -0.5, "
               "vy 0.01 sin(4 pi x), P 2.5, gamma 5/3",
    "sharp": "the slides' sharp state (sph kh.param): rho 2 / 1, vx 0.5 / -0.5 at "
             "|y - 1/2| < 1/4, vy 0.025 sin(4 pi x) Gaussians of width 0.05/sqrt(2) at "
             "y = 1/4, 3/4, P 2.5, gamma 5/3",
}
MCNALLY_DELTA = 0.025


def mcnally_ramp(y, f1, f2, delta=MCNALLY_DELTA):
    """McNally et al. 2012 eqs. 1-4: f1 outside, f2 in the middle, fm = (f1 - f2)/2."""
    fm = 0.5 * (f1 - f2)
    return np.select([y < 0.25, y < 0.5, y < 0.75],
                     [f1 - fm * np.exp((y - 0.25) / delta),
                      f2 + fm * np.exp((0.25 - y) / delta),
                      f2 + fm * np.exp((y - 0.75) / delta)],
                     f1 - fm * np.exp((0.75 - y) / delta))


def initial_state(state, x, y):
    """(rho, vx, vy) at the points x, y of the state."""
    if state == "mcnally":
        return (mcnally_ramp(y, 1.0, 2.0), mcnally_ramp(y, 0.5, -0.5),
                0.01 * np.sin(4.0 * np.pi * x))
    band = np.abs(y - 0.5) < 0.25
    width = 0.05 / np.sqrt(2.0)
    envelope = (np.exp(-(y - 0.25) ** 2 / (2 * width ** 2))
                + np.exp(-(y - 0.75) ** 2 / (2 * width ** 2)))
    return (np.where(band, 2.0, 1.0), np.where(band, 0.5, -0.5),
            0.025 * np.sin(4.0 * np.pi * x) * envelope)


def cell_amplitude(q, x, y, area):
    """McNally's M of the cells (sph.khmode.mode_amplitude, V = dx dy)."""
    rho = q[0]
    cols = dict(x=x.ravel(), y=y.ravel(), vy=(q[2] / rho).ravel(), rho=rho.ravel(),
                m=(rho * area).ravel())
    return khmode.mode_amplitude(cols)


def simulate(state, n, max_time, field_times=()):
    """M at t = 0, 0.05, ..., max_time on an n x n grid, the CPU seconds, and the
    density at `field_times` ({t: n x n array})."""
    from clawpack import pyclaw, riemann  # only here: the tests never need PyClaw

    solver = pyclaw.ClawSolver2D(riemann.euler_4wave_2D)
    solver.dimensional_split = False
    solver.transverse_waves = 2
    solver.limiters = pyclaw.limiters.tvd.MC
    solver.order = 2
    solver.cfl_desired, solver.cfl_max = CFL, 1.0
    solver.all_bcs = pyclaw.BC.periodic
    domain = pyclaw.Domain([0.0, 0.0], [1.0, 1.0], [n, n])
    solution = pyclaw.Solution(4, domain)
    solution.problem_data["gamma"] = GAMMA
    x, y = domain.grid.p_centers
    rho, vx, vy = initial_state(state, x, y)
    q = solution.q
    q[0], q[1], q[2] = rho, rho * vx, rho * vy
    q[3] = 0.5 * rho * (vx ** 2 + vy ** 2) + PRESSURE / (GAMMA - 1.0)

    claw = pyclaw.Controller()
    claw.solution, claw.solver = solution, solver
    claw.tfinal = max_time
    claw.num_output_times = int(round(max_time / DT_OUTPUT))
    claw.output_format = None
    claw.keep_copy = True
    claw.verbosity = 0
    before = resource.getrusage(resource.RUSAGE_SELF)
    claw.run()
    after = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    area = 1.0 / n ** 2
    times = np.array([frame.t for frame in claw.frames])
    amp = np.array([cell_amplitude(frame.q, x, y, area) for frame in claw.frames])
    fields = {t: claw.frames[int(np.argmin(np.abs(times - t)))].q[0].T.copy()
              for t in field_times}
    return times, amp, cpu, fields


def write_fields(path, fields, n):
    """Density maps rho[y, x] of the finest run (2 x 2 cells averaged down to at most
    256^2, float32: a small file), for the figures beside the SPH runs' maps."""
    step = max(1, n // 256)
    arrays = {f"rho_t{t:g}": f.reshape(n // step, step, n // step, step).mean(axis=(1, 3))
              .astype(np.float32) for t, f in fields.items()}
    np.savez_compressed(path, **arrays)
    return path


def settings(state, resolutions, version):
    """The header lines that name what made the table (khmode.read_reference keys)."""
    res = " ".join(str(n) for n in resolutions)
    return [("code", f"PyClaw (clawpack {version}), ClawSolver2D: classic wave "
                     "propagation (LeVeque 2002), Fortran"),
            ("solver", "euler_4wave_2D (Roe), unsplit (dimensional_split False, "
                       "transverse_waves 2), order 2"),
            ("limiter", "MC"),
            ("cfl", f"{CFL:g}"),
            ("state", DESCRIPTION[state]),
            ("resolutions", res),
            ("mode", "M of sph.khmode.mode_amplitude (McNally et al. 2012) on the cells: "
                     "cell centres for the positions, dx dy for m / rho"),
            ("command", f"python benchmarks/kh_reference.py --state {state} "
                        f"--resolutions {res}")]


def write_reference(path, times, series, lines):
    """The table: t, then M at each resolution; header lines `# key value`."""
    names = ["t"] + [f"M_{n}" for n in series]
    header = "\n".join(["kh_reference: KH mode amplitude M(t) from a grid code"]
                       + [f"{key} {value}" for key, value in lines]
                       + ["columns " + " ".join(names)])
    data = np.column_stack([times] + [series[n] for n in series])
    write_table(path, data, header, fmt="%.6e")
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--state", choices=list(MAX_TIME), default="mcnally")
    parser.add_argument("--resolutions", type=int, nargs="+", default=[256, 512])
    parser.add_argument("--out", help="default kh/kh_reference.txt (mcnally) or "
                                      "kh/kh_reference_sharp.txt (sharp)")
    parser.add_argument("--fields", metavar="OUT.npz", help="also save the density of "
                        "the finest run at --field-times (docs/kh/kh_reference_rho.npz)")
    parser.add_argument("--field-times", type=float, nargs="+", default=[1.5, 2.0])
    args = parser.parse_args(argv)
    try:
        import clawpack
    except ImportError:
        print("kh_reference: needs PyClaw: `pip install clawpack` (with gfortran) into "
              "a virtual environment of its own, and run this script with it",
              file=sys.stderr)
        return 2
    series, times = {}, None
    finest = max(args.resolutions)
    for n in args.resolutions:
        start = time.perf_counter()
        wanted = args.field_times if args.fields and n == finest else ()
        times, amp, cpu, fields = simulate(args.state, n, MAX_TIME[args.state], wanted)
        if fields:
            print(f"wrote {write_fields(args.fields, fields, n)}")
        series[n] = amp
        picks = {t: amp[np.argmin(np.abs(times - t))] for t in (0.1, 0.5, 1.0, 1.5)}
        print(f"{args.state} {n}^2: " + ", ".join(f"M({t:g}) = {m:.4f}" for t, m in picks.items())
              + f"; max M = {amp.max():.4f} at t = {times[np.argmax(amp)]:.2f}; "
              f"CPU {cpu:.0f} s, wall {time.perf_counter() - start:.0f} s", flush=True)
        # after each resolution, so that a long run stopped early keeps the coarser ones
        out = write_reference(args.out or OUT[args.state], times, series,
                              settings(args.state, list(series), clawpack.__version__))
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
