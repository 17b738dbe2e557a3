# sph -- the course workflow.  Edit the OPT lines (comment out with #) and SYSTYPE,
# then `make`.  Exactly one scene flag.  See README.md.

#OPT += -DPERIODIC=1.0
OPT += -DONE_D_SHOCKTUBE
#OPT += -DTWO_D_KH
#OPT += -DTHREE_D_SEDOV
#OPT += -DREDUCEVISC
#OPT += -DAC
#OPT += -DGSPH          # Godunov SPH (Inutsuka 2002); not with REDUCEVISC or AC

SYSTYPE = "with_omp"
#SYSTYPE = "without_omp"
OPT += -DOMP=2

PYTHON ?= python3
export OPT SYSTYPE

.PHONY: all build deps run test solutions clean

# Build the extension in place (sph/_sph*.so); a change of OPT forces a full rebuild.
all build:
	$(PYTHON) setup.py -q build_ext --inplace

# Install what building, plotting and testing need.
deps:
	$(PYTHON) -m pip install -q -r requirements.txt

# Set-up and main job: install, build, run the shock tube, plot t = 0.1 against the
# exact solution and print the L1 errors.  (Needs the ONE_D_SHOCKTUBE OPT line.)
run: deps build
	cd shocktube && $(PYTHON) ../sph shocktube.param
	$(PYTHON) -m sph.plot shocktube/shocktube_10.txt --reference shocktube/solution.txt \
		--out shocktube/shocktube_10.png
	$(PYTHON) -m sph.compare shocktube/shocktube_10.txt shocktube/solution.txt

# The test suite builds the variants it needs in its own folders (tests/.builds).
test: deps
	$(PYTHON) -m pytest -q tests

# Regenerate the exact reference solutions.
solutions:
	$(PYTHON) -m sph.riemann --time 0.1 --out shocktube/solution.txt
	$(PYTHON) -m sph.sedov_exact --time 0.04 --out sedov/sedov_raw

clean:
	rm -rf build sph/_sph*.so tests/.builds
