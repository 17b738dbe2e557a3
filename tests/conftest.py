"""Test fixtures: builds of the C core with given OPT flags, each in its own folder
under tests/.builds (sph.variants.Build), never touching the user's in-place build.

`build(opt)` returns a Build whose `run(param_file, cwd)` runs `python -m sph` with that
build first on PYTHONPATH, and whose `module()` imports its extension in this process
(under a name of its own, so several variants can be loaded side by side).
"""
import functools
import os

import pytest

from sph.params import read_params, write_params
from sph.variants import ROOT, Build, built  # noqa: F401  (ROOT is used by test modules)

# The tube with individual steps takes the global step in every output interval by
# itself, as its bins would take more updates (csrc/integrate_individual.c,
# choose_steps); the tests of the individual steps' own machinery in 1-D build with
# this, which never chooses the global step.
NEVER_GLOBAL = "-DINDIVIDUAL_UPDATE_PRICE=0"


@pytest.fixture(scope="session")
def build():
    """build(opt, systype="with_omp") -> a compiled Build, compiled once per session."""
    return built


@functools.lru_cache(maxsize=None)
def built_with_cflags(opt, cflags, folder):
    """Build(opt) compiled with CFLAGS `cflags` (setuptools appends them to its own) in
    tests/.builds/`folder`, once per process."""
    old = os.environ.get("CFLAGS")
    os.environ["CFLAGS"] = cflags
    try:
        return Build(opt, base=os.path.join(ROOT, "tests", ".builds", folder)).ensure()
    finally:
        if old is None:
            del os.environ["CFLAGS"]
        else:
            os.environ["CFLAGS"] = old


@pytest.fixture(scope="session")
def build_individual():
    """build_individual(opt) -> a build with individual steps in every output interval
    (NEVER_GLOBAL)."""
    return lambda opt: built_with_cflags(opt, NEVER_GLOBAL, "never-global")


def write_param(folder, name, **values):
    """Write a parameter file `name` in `folder` from keyword values; returns its path."""
    return write_params(os.path.join(folder, name), values)


def scene_params(param_file, options="", **changes):
    """The values of one of the scenes' own parameter files (`param_file` from the
    project's root, holding the keys of the OPT names in `options`), with `changes`:
    the tests run the shipped scenes, smaller or shorter, not copies of them.  (Read
    without the scene flag, so that no optional key is filled in.)"""
    values = read_params(os.path.join(ROOT, param_file), set(options.split()))
    values.update(changes)
    return values


SHOCKTUBE = scene_params("shocktube/shocktube.param")
SHOCK_VISC = scene_params("shocktube/shock_variable_alpha.param", "REDUCEVISC")
SHOCK_AC = scene_params("shocktube/shock_ac.param", "REDUCEVISC AC")

# the builds most tests use
PLAIN = "-DONE_D_SHOCKTUBE -DOMP=2"
ONE_D_AC = "-DONE_D_SHOCKTUBE -DREDUCEVISC -DAC -DOMP=2"
KH_PLAIN = "-DTWO_D_KH -DOMP=2"
SEDOV_PLAIN = "-DTHREE_D_SEDOV -DOMP=2"


def output_number(line, key):
    """The integer after `key` in an output line of a run ("t = ... step 182 ...
    updates 45500 woken 0 ..."); None when the line has no such key."""
    if f" {key} " not in line:
        return None
    return int(line.split(f" {key} ")[1].split()[0])


def assert_clean(result):
    """No Python traceback reaches the user."""
    assert "Traceback" not in result.stderr, result.stderr
    assert "Traceback" not in result.stdout, result.stdout


def assert_one_error_line(result, status, *phrases):
    """Exit `status` with exactly one line on stderr, "sph: error: ...", holding every
    phrase."""
    assert_clean(result)
    assert result.returncode == status, (result.returncode, result.stderr)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("sph: error: "), lines[0]
    for phrase in phrases:
        assert phrase in lines[0], f"{phrase!r} not in {lines[0]!r}"
