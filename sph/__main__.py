"""`python ../sph PARAMFILE` (the slides' `../sph`) and `python -m sph PARAMFILE`; also
`python ../sph compare|plot|khmode|regress ARGS` (sph.cli).

Run as a directory, Python puts the package folder itself on sys.path; replace it by
its parent so that this checkout's package and build are the ones imported.
"""
import os
import sys

if not __package__:
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[0] = os.path.dirname(here)
    from sph.cli import main
else:
    from .cli import main

sys.exit(main())
