"""Bit-for-bit identical outputs for 1 and 2 threads, in every dimension and option
(GSPH's gradient pass and pair loop included),
and for builds of different vector width.

Every loop is in gather form and writes only its own particle, so the thread count
cannot change a single bit.  Below PARALLEL_MIN_PARTICLES particles the core runs
serially (a parallel region costs more than the loop), so each case here has more
particles than that, and the test checks it: otherwise it would prove nothing.
The force loop sums in a fixed number of lanes (hydro.c), so a build for this
machine's widest vectors gives the bits of the default SSE2 build.
"""
import os
import shutil
import subprocess

import pytest

from conftest import SHOCK_AC, SHOCKTUBE, built_with_cflags, scene_params, write_param

KH = scene_params("kh/kh3.param", "REDUCEVISC AC", OutputFileBase="kh", Ngrid=96,
                  MaxTime=0.1, DtOutput=0.05)
SEDOV = scene_params("sedov/sedov3.param", "REDUCEVISC AC", OutputFileBase="sedov",
                     Ngrid=17, MaxTime=0.004, DtOutput=0.002)
TUBE = dict(SHOCKTUBE, Ngrid=8000, MaxTime=0.01, DtOutput=0.005)
TUBE_GSPH = scene_params("shocktube/shock_gsph.param", "GSPH", Ngrid=8000, MaxTime=0.01,
                         DtOutput=0.005)
KH_GSPH = scene_params("kh/kh_gsph.param", "GSPH", Ngrid=96, MaxTime=0.1, DtOutput=0.05)
# 50 neighbours: Ngrid 80 (4800 particles) is above the serial threshold and cheaper
KH_GSPH_WENDLAND = scene_params("kh/kh_gsph_wendland.param", "GSPH WENDLAND_C4", Ngrid=80,
                                MaxTime=0.05, DtOutput=0.025)
SEDOV_GSPH = scene_params("sedov/sedov_gsph.param", "GSPH", Ngrid=17, MaxTime=0.004,
                          DtOutput=0.002)
# the best KH set, CULLEN_DEHNEN + WENDLAND_C6 + IAD: the moment matrix and the velocity
# gradient of the density pass, the neighbours' matrices in the force's blocks and the
# switch's pass before the force (Ngrid 80, 6400 particles, is above the
# serial threshold)
KH_BEST = scene_params("kh/kh_mcnally_best.param", "TWO_D_KH CULLEN_DEHNEN WENDLAND_C6 IAD",
                       OutputFileBase="kh", Ngrid=80, MaxTime=0.04, DtOutput=0.02)
# individual time steps: the limiter's wake-up marks are written by several threads
# (an integer maximum), the rest is gather form as with the global step
SEDOV_PLAIN = scene_params("sedov/sedov.param", OutputFileBase="sedov", Ngrid=17,
                           MaxTime=0.004, DtOutput=0.002)

TUBE_CD = scene_params("shocktube/shock_cd.param", "CULLEN_DEHNEN", Ngrid=8000,
                      MaxTime=0.01, DtOutput=0.005)

CASES = {
    "1d": ("-DONE_D_SHOCKTUBE -DOMP=2", TUBE),
    "1d-periodic-visc-ac": ("-DONE_D_SHOCKTUBE -DPERIODIC=1.0 -DREDUCEVISC -DAC -DOMP=2",
                            dict(SHOCK_AC, **TUBE)),
    "2d-kh-visc-ac": ("-DTWO_D_KH -DREDUCEVISC -DAC -DOMP=2", KH),
    "3d-sedov-visc-ac": ("-DTHREE_D_SEDOV -DREDUCEVISC -DAC -DOMP=2", SEDOV),
    "1d-gsph": ("-DONE_D_SHOCKTUBE -DGSPH -DOMP=2", TUBE_GSPH),
    "2d-kh-gsph": ("-DTWO_D_KH -DGSPH -DOMP=2", KH_GSPH),
    "2d-kh-gsph-wendland": ("-DTWO_D_KH -DGSPH -DWENDLAND_C4 -DOMP=2", KH_GSPH_WENDLAND),
    "3d-sedov-gsph": ("-DTHREE_D_SEDOV -DGSPH -DOMP=2", SEDOV_GSPH),
    # the tube chooses the global step in every interval; "-steps" never does (conftest)
    "1d-individual": ("-DONE_D_SHOCKTUBE -DINDIVIDUAL_TIMESTEPS -DOMP=2", TUBE),
    "1d-individual-steps": ("-DONE_D_SHOCKTUBE -DINDIVIDUAL_TIMESTEPS -DOMP=2", TUBE),
    "2d-kh-individual-visc-ac": ("-DTWO_D_KH -DREDUCEVISC -DAC -DINDIVIDUAL_TIMESTEPS -DOMP=2",
                                 KH),
    "3d-sedov-individual": ("-DTHREE_D_SEDOV -DINDIVIDUAL_TIMESTEPS -DOMP=2", SEDOV_PLAIN),
    "3d-sedov-gsph-individual": ("-DTHREE_D_SEDOV -DGSPH -DINDIVIDUAL_TIMESTEPS -DOMP=2",
                                 SEDOV_GSPH),
    "1d-iad": ("-DONE_D_SHOCKTUBE -DIAD -DOMP=2", TUBE),
    "2d-kh-best": ("-DTWO_D_KH -DCULLEN_DEHNEN -DWENDLAND_C6 -DIAD -DOMP=2", KH_BEST),
    "1d-individual-iad": ("-DONE_D_SHOCKTUBE -DIAD -DINDIVIDUAL_TIMESTEPS -DOMP=2", TUBE),
    "3d-sedov-individual-refresh": (
        "-DTHREE_D_SEDOV -DINDIVIDUAL_TIMESTEPS -DREFRESH_SLEEPERS -DOMP=2", SEDOV_PLAIN),
    # Cullen & Dehnen: the switch's pass before the force pass, and the velocity gradient
    "1d-cd-individual": ("-DONE_D_SHOCKTUBE -DCULLEN_DEHNEN -DINDIVIDUAL_TIMESTEPS -DOMP=2",
                         TUBE_CD),
}
NEVER_GLOBAL_CASES = {"1d-individual-steps", "1d-individual-iad", "1d-cd-individual"}


def outputs(folder, base):
    names = sorted(f for f in os.listdir(folder)
                   if f.startswith(base + "_") and f.endswith(".txt"))
    contents = {}
    for name in names:
        with open(os.path.join(folder, name), "rb") as f:
            contents[name] = f.read()
    return contents


def run_outputs(variant, folder, params, threads):
    os.makedirs(folder)
    write_param(folder, "run.param", **params)
    result = variant.run("run.param", folder, threads=threads)
    assert result.returncode == 0, result.stderr
    assert f"{threads} thread(s)" in result.stdout
    npart = int(result.stdout.split(" particles")[0].split()[-1])
    # the parallel code paths are taken only above this many particles
    assert npart > variant.module().PARALLEL_MIN_PARTICLES
    got = outputs(folder, params["OutputFileBase"])
    base = params["OutputFileBase"]
    assert set(got) == {f"{base}_{k}.txt" for k in range(3)} | {f"{base}_conservation.txt"}
    return got


@pytest.mark.parametrize("case", list(CASES))
def test_one_and_two_threads_bit_identical(build, build_individual, tmp_path, case):
    opt, params = CASES[case]
    variant = build_individual(opt) if case in NEVER_GLOBAL_CASES else build(opt)
    one, two = (run_outputs(variant, str(tmp_path / str(n)), params, n) for n in (1, 2))
    for name in one:
        assert one[name] == two[name], name


def machine_has_avx2():
    try:
        with open("/proc/cpuinfo") as f:
            return " avx2" in f.read()
    except OSError:
        return False


def uses_ymm_registers(variant):
    """Whether objdump finds 256-bit vector instructions in the build's extension."""
    folder = os.path.join(variant.lib, "sph")
    so = next(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".so"))
    text = subprocess.run(["objdump", "-d", so], capture_output=True, text=True).stdout
    return "%ymm" in text


@pytest.mark.skipif(not machine_has_avx2(),
                    reason="no AVX2 here: -march=native would build the SSE2 code again")
@pytest.mark.parametrize("case", ["2d-kh-visc-ac", "3d-sedov-visc-ac"])
def test_wider_vectors_give_the_same_bits(build, tmp_path, case):
    opt, params = CASES[case]
    default = build(opt)
    # setuptools appends CFLAGS to its flags; on some CPUs (AMD Zen 1) gcc's native
    # tuning prefers 128-bit vectors, so the width is asked for as well
    native = built_with_cflags(opt, "-march=native -mprefer-vector-width=256",
                               "march-native-256")
    if shutil.which("objdump"):  # the flag arrived: the native build uses AVX registers
        assert uses_ymm_registers(native) and not uses_ymm_registers(default)
    plain = run_outputs(default, str(tmp_path / "sse2"), params, 2)
    wide = run_outputs(native, str(tmp_path / "native"), params, 2)
    for name in plain:
        assert plain[name] == wide[name], name


def test_serial_build_gives_the_same_numbers(build, tmp_path):
    """SYSTYPE "without_omp" compiles without OpenMP: the same numbers, bit for bit
    (only the header's options line differs)."""
    params = dict(SHOCKTUBE, MaxTime=0.02, DtOutput=0.01)
    data = {}
    for systype in ("with_omp", "without_omp"):
        folder = str(tmp_path / systype)
        os.makedirs(folder)
        write_param(folder, "shocktube.param", **params)
        result = build("-DONE_D_SHOCKTUBE -DOMP=2", systype).run("shocktube.param", folder)
        assert result.returncode == 0, result.stderr
        with open(os.path.join(folder, "shocktube_2.txt")) as f:
            lines = f.read().splitlines()
        options = [line for line in lines if line.startswith("# options")]
        assert options and (f"SYSTYPE={systype}" in options[0])
        data[systype] = [line for line in lines if not line.startswith("# options")]
    assert data["with_omp"] == data["without_omp"]
