"""`python ../sph PARAMFILE` (the slides' `../sph`) and `python -m sph PARAMFILE`.

Run as a directory, Python puts the package folder itself on sys.path; replace it by
its parent so that this checkout's package and build are the ones imported.
"""
import os
import sys

# A run never calls BLAS, but numpy's OpenBLAS starts a pool of worker threads at
# import that spin for a while: on the 1-D shock tube at Ngrid 4000 they cost 0.08 CPU
# seconds (5%), and with OMP_NUM_THREADS=2 they compete with the run's threads for the
# cores.  One BLAS thread, unless the user asked otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

if not __package__:
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[0] = os.path.dirname(here)
    from sph.cli import main
else:
    from .cli import main

sys.exit(main())
