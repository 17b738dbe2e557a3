"""Command line: `sph PARAMFILE` (or `python ../sph PARAMFILE`, `python -m sph ...`)."""
import argparse
import os
import signal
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


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="sph", description="Run an SPH parameter file with the compiled build.")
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
