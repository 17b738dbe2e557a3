# sph -- the course workflow.  Edit the OPT lines (comment out with #) and SYSTYPE,
# then `make`.  Exactly one scene flag.  See README.md.

#OPT += -DPERIODIC=1.0
OPT += -DONE_D_SHOCKTUBE
#OPT += -DTWO_D_KH
#OPT += -DTHREE_D_SEDOV
#OPT += -DREDUCEVISC
#OPT += -DCULLEN_DEHNEN    # beyond the slides: Cullen & Dehnen (2010)'s viscosity switch (docs/methods.md); not with REDUCEVISC, GSPH
#OPT += -DAC
#OPT += -DGSPH            # beyond the slides: Godunov SPH (README); not with REDUCEVISC, AC
#OPT += -DGSPH_ANRS       # beyond the slides: GSPH with Toro's non-iterative pair solver (README); needs GSPH
#OPT += -DWENDLAND_C4     # beyond the slides: Wendland C4 kernel (README)
#OPT += -DWENDLAND_C6     # beyond the slides: Wendland C6 kernel (README); not with WENDLAND_C4
#OPT += -DIAD             # beyond the slides: linear-exact (integral approach) gradients in the force (README); not with GSPH
#OPT += -DINDIVIDUAL_TIMESTEPS   # beyond the slides: individual time steps (README)
#OPT += -DREFRESH_SLEEPERS       # beyond the slides: with INDIVIDUAL_TIMESTEPS, the sleeping neighbours' density every step (README)

SYSTYPE = "with_omp"
#SYSTYPE = "without_omp"
OPT += -DOMP=2

PYTHON ?= python3
export OPT SYSTYPE

.PHONY: all build deps test-deps run test regress regress-update solutions kh-reference clean

# Build the extension in place (sph/_sph*.so); a change of OPT forces a full rebuild.
# On a machine without the build requirements, they are installed first.
all build:
	@$(PYTHON) -c "import Cython, numpy, setuptools" 2>/dev/null || $(MAKE) --no-print-directory deps
	$(PYTHON) setup.py -q build_ext --inplace

# Install what building, plotting and testing need.
deps:
	$(PYTHON) -m pip install -q -r requirements.txt

# The same, with the test tools at the versions CI uses (constraints.txt).
test-deps:
	$(PYTHON) -m pip install -q -r requirements.txt -c constraints.txt

# Set-up and main job: install, build, run the shock tube, plot t = 0.1 against the
# exact solution and print the L1 errors.  (Needs the ONE_D_SHOCKTUBE OPT line.)
run: deps build
	cd shocktube && $(PYTHON) ../sph shocktube.param
	$(PYTHON) -m sph.plot shocktube/shocktube_10.txt --reference shocktube/solution.txt \
		--out shocktube/shocktube_10.png
	$(PYTHON) -m sph.compare shocktube/shocktube_10.txt shocktube/solution.txt

# The test suite builds the variants it needs in its own folders (tests/.builds); its
# files are spread over one pytest-xdist worker per core (each file on one worker, so
# its module fixtures are made once).
test: test-deps
	$(PYTHON) -m pytest -q -n auto --dist loadfile tests

# Have the outputs changed?  Rebuild, rerun short versions of the parameter files this
# build runs (or only PARAM=shocktube/shock_ac.param ...) in a temporary folder and
# compare each snapshot with the references of this option set in tests/regress/:
# "same bits", or per column the largest difference (also in units of the L1 error
# against the exact solution).  sph.regress exits 0 same bits, 1 differs, 2 nothing
# to compare with (make itself exits 2 on either failure).
regress: build
	$(PYTHON) -m sph.regress $(PARAM)

# Remake the references of this build's option set (of every option set that has
# parameter files, each compiled in tests/.builds: python -m sph.regress --update --all-sets).
regress-update: build
	$(PYTHON) -m sph.regress --update $(PARAM)

# Regenerate the exact reference solutions.
solutions:
	$(PYTHON) -m sph.riemann --time 0.1 --out shocktube/solution.txt
	$(PYTHON) -m sph.sedov_exact --time 0.04 --out sedov/sedov_raw

# Regenerate the grid-code Kelvin-Helmholtz references (kh/kh_reference.txt, the
# sharp state's kh/kh_reference_sharp.txt and docs/kh/kh_reference_rho.npz) with
# PyClaw, in a venv of its own (PyClaw is no dependency of sph; it needs gfortran).
# About 25 CPU minutes, most of it the 512^2 run.
KH_VENV ?= .venv-kh
kh-reference:
	test -x $(KH_VENV)/bin/python || $(PYTHON) -m venv $(KH_VENV)
	$(KH_VENV)/bin/python -m pip install -q numpy matplotlib meson-python meson ninja
	$(KH_VENV)/bin/python -m pip install -q --no-build-isolation clawpack
	$(KH_VENV)/bin/python benchmarks/kh_reference.py --state mcnally \
		--resolutions 128 256 512 --fields docs/kh/kh_reference_rho.npz
	$(KH_VENV)/bin/python benchmarks/kh_reference.py --state sharp --resolutions 128 256

clean:
	rm -rf build sph/_sph*.so tests/.builds
