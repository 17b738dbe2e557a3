"""Bit-for-bit identical outputs for 1 and 2 threads, in every dimension and option.

Every loop is in gather form and writes only its own particle, so the thread count
cannot change a single bit.  Below PARALLEL_MIN_PARTICLES particles the core runs
serially (a parallel region costs more than the loop), so each case here has more
particles than that, and the test checks it: otherwise it would prove nothing.
"""
import os

import pytest

from conftest import SHOCK_AC, SHOCKTUBE, scene_params, write_param

KH = scene_params("kh/kh3.param", "REDUCEVISC AC", OutputFileBase="kh", Ngrid=96,
                  MaxTime=0.1, DtOutput=0.05)
SEDOV = scene_params("sedov/sedov3.param", "REDUCEVISC AC", OutputFileBase="sedov",
                     Ngrid=17, MaxTime=0.004, DtOutput=0.002)
TUBE = dict(SHOCKTUBE, Ngrid=8000, MaxTime=0.01, DtOutput=0.005)

CASES = {
    "1d": ("-DONE_D_SHOCKTUBE -DOMP=2", TUBE),
    "1d-periodic-visc-ac": ("-DONE_D_SHOCKTUBE -DPERIODIC=1.0 -DREDUCEVISC -DAC -DOMP=2",
                            dict(SHOCK_AC, **TUBE)),
    "2d-kh-visc-ac": ("-DTWO_D_KH -DREDUCEVISC -DAC -DOMP=2", KH),
    "3d-sedov-visc-ac": ("-DTHREE_D_SEDOV -DREDUCEVISC -DAC -DOMP=2", SEDOV),
}


def outputs(folder, base):
    names = sorted(f for f in os.listdir(folder)
                   if f.startswith(base + "_") and f.endswith(".txt"))
    contents = {}
    for name in names:
        with open(os.path.join(folder, name), "rb") as f:
            contents[name] = f.read()
    return contents


@pytest.mark.parametrize("case", list(CASES))
def test_one_and_two_threads_bit_identical(build, tmp_path, case):
    opt, params = CASES[case]
    variant = build(opt)
    got = {}
    for threads in (1, 2):
        folder = str(tmp_path / str(threads))
        os.makedirs(folder)
        write_param(folder, "run.param", **params)
        result = variant.run("run.param", folder, threads=threads)
        assert result.returncode == 0, result.stderr
        assert f"{threads} thread(s)" in result.stdout
        npart = int(result.stdout.split(" particles")[0].split()[-1])
        # the parallel code paths are taken only above this many particles
        assert npart > variant.module().PARALLEL_MIN_PARTICLES
        got[threads] = outputs(folder, params["OutputFileBase"])
    base = params["OutputFileBase"]
    expected = {f"{base}_{k}.txt" for k in range(3)} | {f"{base}_conservation.txt"}
    assert set(got[1]) == set(got[2]) == expected
    for name in got[1]:
        assert got[1][name] == got[2][name], name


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
