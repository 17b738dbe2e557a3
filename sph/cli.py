"""Command line of sph: run a parameter file, or one of the analysis tools.

    sph PARAMFILE [--restart SNAPSHOT]      a run (the compiled build)
    sph compare SNAPSHOT REFERENCE [...]    sph.compare: L1 errors against a reference
    sph plot SNAPSHOT ... [...]             sph.plot: plots and maps
    sph plot kh_*.txt --movie kh.gif        a KH density movie (.mp4 with ffmpeg)
    sph plot sedov_4.txt --slice [Z0] [--reference sedov_raw]
                                            a Sedov density map in the plane z = Z0
    sph khmode --runs kh kh2 kh3 [...]      sph.khmode: Kelvin-Helmholtz mode growth
    sph regress [...]                       sph.regress: regression checks

`sph` is spelled `python ../sph` in a scene folder of the checkout (the slides'
`../sph`: no install, no PYTHONPATH) and `python -m sph` where the package is
importable; all work the same way.  `sph TOOL --help` prints the tool's own help,
`sph --help` lists the tools.  The tools import no compiled code.
"""
import argparse
import importlib
import os
import sys

# Before numpy is imported (by .run): a run never calls BLAS, but numpy's OpenBLAS
# starts a pool of worker threads at import that spin for a while.  On the 1-D shock
# tube at Ngrid 4000 they cost 0.08 CPU seconds (5%), and with OMP_NUM_THREADS=2 they
# compete with the run's threads for the cores.  One BLAS thread, unless the user
# asked otherwise.  Here, not in __main__.py: the installed `sph` command starts here.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from . import core
from .buildopts import OptError
from .params import ParamError

# subcommand -> (module whose main(argv) -> exit status it runs, what it does);
# imported only when chosen, so that a missing or broken tool leaves the others working
TOOLS = {
    "compare": ("sph.compare", "L1 errors of a snapshot against an exact solution"),
    "plot": ("sph.plot", "plots and maps of snapshots, Sedov slices, KH movies"),
    "khmode": ("sph.khmode", "Kelvin-Helmholtz mode amplitude and growth rate"),
    "regress": ("sph.regress", "regression checks"),
}


def main(argv=None):
    """`sph TOOL ARGS` runs the tool's main(ARGS); anything else is a run."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in TOOLS:
        return run_tool(argv[0], argv[1:])
    return run_paramfile(argv)


def run_tool(name, argv):
    module_name = TOOLS[name][0]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name != module_name:  # the tool is there but one of its imports is not
            raise
        print(f"sph: error: `sph {name}` needs {module_name}, which this checkout does "
              "not have", file=sys.stderr)
        return 2
    return module.main(argv)


def _run_parser():
    tools = "\n".join(f"  {name:<9s} {what}" for name, (_, what) in TOOLS.items())
    return argparse.ArgumentParser(
        prog="sph", usage="sph [-h] [--restart SNAPSHOT] PARAMFILE\n"
                          f"       sph {{{','.join(TOOLS)}}} ARGS",
        description="Run an SPH parameter file with the compiled build, or a tool.",
        epilog=f"tools (`sph TOOL --help` for each):\n{tools}",
        formatter_class=argparse.RawDescriptionHelpFormatter)


def run_paramfile(argv):
    parser = _run_parser()
    parser.add_argument("paramfile", help="parameter file, e.g. shocktube.param")
    parser.add_argument("--restart", metavar="SNAPSHOT",
                        help="continue from this snapshot (e.g. shocktube_5.txt)")
    args = parser.parse_args(argv)
    from .run import Interrupted, RunStopped, run  # after parsing: --help needs no build
    try:
        run(args.paramfile, restart=args.restart)
    except (ParamError, OptError, core.BuildMissing) as err:
        print(f"sph: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"sph: error: {err}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"sph: error: not enough memory for the particles of {args.paramfile}: "
              "lower Ngrid", file=sys.stderr)
        return 1
    except RunStopped as err:
        print(f"\nsph: run stopped: {err}", file=sys.stderr)
        return 1
    except Interrupted as sig:
        return 128 + sig.signum
    return 0
