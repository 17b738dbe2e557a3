"""The OPT flags and SYSTYPE: parsed and checked before anything is compiled
(sph.buildopts, used by setup.py), reported by the built module and recorded in the
outputs; a change of OPT rebuilds."""
import glob
import importlib.util
import os
import shutil
import subprocess
import sys
import time

import pytest

from conftest import ROOT, SHOCKTUBE, write_param
from sph.buildopts import OptError, parse_opt, parse_systype
from sph.snapshot import read_header

SCENE_FLAGS = ("-DONE_D_SHOCKTUBE", "-DTWO_D_KH", "-DTHREE_D_SEDOV")


@pytest.mark.parametrize("opt,expected", [
    ("-DONE_D_SHOCKTUBE", {"ONE_D_SHOCKTUBE": None}),
    ("-DONE_D_SHOCKTUBE -DOMP=2", {"ONE_D_SHOCKTUBE": None, "OMP": "2"}),
    ("  -DTWO_D_KH\t-DREDUCEVISC -DAC -DOMP=4 ",
     {"TWO_D_KH": None, "REDUCEVISC": None, "AC": None, "OMP": "4"}),
    ("-DPERIODIC=1.0 -DTHREE_D_SEDOV", {"THREE_D_SEDOV": None, "PERIODIC": "1.0"}),
    ("-DONE_D_SHOCKTUBE -DPERIODIC=2 -DREDUCEVISC",
     {"ONE_D_SHOCKTUBE": None, "PERIODIC": "2", "REDUCEVISC": None}),
    ("-DTHREE_D_SEDOV -DPERIODIC=0.5e1 -DOMP=16",
     {"THREE_D_SEDOV": None, "PERIODIC": "0.5e1", "OMP": "16"}),
])
def test_parse_opt_accepts(opt, expected):
    assert parse_opt(opt) == expected


def rejected(opt):
    with pytest.raises(OptError) as info:
        parse_opt(opt)
    return str(info.value)


def lists_allowed(message):
    for flag in SCENE_FLAGS + ("-DREDUCEVISC", "-DAC", "-DPERIODIC", "-DOMP"):
        assert flag in message, message


@pytest.mark.parametrize("opt,token", [
    ("-DONE_D_SHOCKTUBE -DFOO", "-DFOO"),
    ("-DONE_D_SHOCKTUBE -DFOO=1", "-DFOO=1"),
    ("-Done_d_shocktube", "-Done_d_shocktube"),
    ("-DTWO_D_KH -DREDUCEVIS", "-DREDUCEVIS"),
])
def test_unknown_flag(opt, token):
    message = rejected(opt)
    assert token in message
    lists_allowed(message)


@pytest.mark.parametrize("opt,token", [
    ("ONE_D_SHOCKTUBE", "ONE_D_SHOCKTUBE"),
    ("-DONE_D_SHOCKTUBE OMP=2", "OMP=2"),
    ("-DONE_D_SHOCKTUBE -D", "-D"),
    ("-DONE_D_SHOCKTUBE -UAC", "-UAC"),
])
def test_token_without_d(opt, token):
    message = rejected(opt)
    assert f"'{token}'" in message
    lists_allowed(message)


@pytest.mark.parametrize("opt", ["", "-DOMP=2", "-DREDUCEVISC -DAC -DPERIODIC=1.0"])
def test_no_scene(opt):
    message = rejected(opt)
    assert "exactly one scene" in message
    for flag in SCENE_FLAGS:
        assert flag in message


@pytest.mark.parametrize("opt", ["-DONE_D_SHOCKTUBE -DTWO_D_KH",
                                 "-DTHREE_D_SEDOV -DOMP=2 -DONE_D_SHOCKTUBE",
                                 "-DONE_D_SHOCKTUBE -DTWO_D_KH -DTHREE_D_SEDOV"])
def test_two_scenes(opt):
    message = rejected(opt)
    assert "exactly one scene" in message
    for flag in opt.split():
        if flag in SCENE_FLAGS:
            assert flag in message  # names the scenes it found


@pytest.mark.parametrize("flag,what", [
    ("-DPERIODIC=abc", "box size"), ("-DPERIODIC=-1", "box size"),
    ("-DPERIODIC=0", "box size"), ("-DPERIODIC=nan", "box size"),
    ("-DPERIODIC", "box size"), ("-DPERIODIC=", "box size"),
    ("-DOMP=0", "threads"), ("-DOMP=two", "threads"), ("-DOMP=-2", "threads"),
    ("-DOMP=2.5", "threads"), ("-DOMP", "threads"),
])
def test_bad_values(flag, what):
    message = rejected(f"-DONE_D_SHOCKTUBE {flag}")
    assert flag.split("=")[0] in message and what in message
    if "=" in flag and flag.split("=")[1]:
        assert flag in message  # the bad value itself is quoted


@pytest.mark.parametrize("flag", [
    "-DPERIODIC=inf",    # float() takes it; the C compiler has no 'inf'
    "-DPERIODIC=1e400",  # float() rounds it to inf: an infinite box
    "-DPERIODIC=1_0",    # float() takes digit separators, C does not
    "-DOMP=1_000",       # int() takes digit separators, C does not
    "-DOMP=010",         # int() reads 10, C reads octal 8 threads
])
def test_values_the_compiler_would_read_otherwise(flag):
    """A value Python's float()/int() accept but the C preprocessor does not read as
    the same positive finite number must be stopped here, not by gcc (or not at all)."""
    message = rejected(f"-DONE_D_SHOCKTUBE {flag}")
    assert flag in message


@pytest.mark.parametrize("opt", ["-DONE_D_SHOCKTUBE -DAC -DAC", "-DTWO_D_KH -DOMP=2 -DOMP=4"])
def test_flag_twice(opt):
    assert "twice" in rejected(opt)


@pytest.mark.parametrize("opt", ["-DONE_D_SHOCKTUBE=1", "-DREDUCEVISC=1 -DTWO_D_KH"])
def test_switch_with_value(opt):
    message = rejected(opt)
    assert opt.split()[0].split("=")[0] in message


@pytest.mark.parametrize("text,value", [
    ('"with_omp"', "with_omp"), (' "without_omp"   ', "without_omp"),
    ("with_omp", "with_omp"), ("'without_omp'", "without_omp")])
def test_parse_systype_accepts(text, value):
    assert parse_systype(text) == value


@pytest.mark.parametrize("text", ['"with_gpu"', "", "with-omp", "WITH_OMP"])
def test_parse_systype_rejects(text):
    with pytest.raises(OptError) as info:
        parse_systype(text)
    message = str(info.value)
    assert text.strip('"') in message and "with_omp" in message and "without_omp" in message


# ---- setup.py stops before compiling ----

def run_setup(tmp_path, **env):
    environment = {**os.environ, "SYSTYPE": "with_omp", **env}
    start = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "setup.py", "build_ext", "--build-lib", str(tmp_path / "lib"),
         "--build-temp", str(tmp_path / "tmp")],
        cwd=ROOT, env=environment, capture_output=True, text=True, timeout=120)
    return result, time.perf_counter() - start


@pytest.mark.parametrize("env,words", [
    (dict(OPT="-DONE_D_SHOCKTUBE -DTWO_D_KH"), ["-DONE_D_SHOCKTUBE", "-DTWO_D_KH"]),
    (dict(OPT="-DONE_D_SHOCKTUBE -DFOO"), ["-DFOO", "allowed flags"]),
    (dict(OPT="-DONE_D_SHOCKTUBE", SYSTYPE='"with_gpu"'), ["with_gpu", "without_omp"]),
])
def test_setup_stops_on_bad_opt(tmp_path, env, words):
    result, seconds = run_setup(tmp_path, **env)
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("sph build: ") and "Traceback" not in result.stderr
    for word in words:
        assert word in last, last
    # nothing was compiled: a compile of the core takes ~8 s and leaves objects
    assert not glob.glob(str(tmp_path / "**" / "*.o"), recursive=True)
    assert not glob.glob(str(tmp_path / "**" / "*.so"), recursive=True)
    assert seconds < 30  # interpreter + setuptools start-up only (~1 s), however slow


def test_setup_without_build_requirements_says_make_deps(tmp_path):
    """Issue 14: a fresh machine without Cython or numpy gets one line naming `make
    deps`, not a ModuleNotFoundError traceback (an interpreter in a new virtual
    environment without packages stands in for it; `make` itself installs them first
    when the import check fails)."""
    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True,
                   timeout=120)
    python = str(bare / "bin" / "python")
    result = subprocess.run([python, "setup.py", "build_ext", "--inplace"], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith("sph build: ") and "make deps" in lines[0], lines[0]
    assert "is not installed" in lines[0]


def test_make_installs_build_requirements_when_missing(tmp_path):
    """`make` (the slides' step) runs `make deps` first when the build requirements do
    not import.  `make -n` prints the commands instead of running them, except the
    check, whose line calls $(MAKE): so with a bare interpreter the pip install of
    `make deps` appears, with this one (which has them) it does not."""
    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True,
                   timeout=120)

    def dry_run(python):
        return subprocess.run(["make", "-n", "build", f"PYTHON={python}"], cwd=ROOT,
                              capture_output=True, text=True, timeout=120).stdout

    install = "-m pip install -q -r requirements.txt"
    assert install in dry_run(bare / "bin" / "python")
    assert install not in dry_run(sys.executable)


# ---- the built module and the outputs record the options ----

VISC_BUILD = "-DONE_D_SHOCKTUBE -DREDUCEVISC -DOMP=2"


def test_module_reports_options(build):
    module = build(VISC_BUILD).module()
    words = module.OPTIONS.split()
    assert set(words) == {"ONE_D_SHOCKTUBE", "REDUCEVISC", "SYSTYPE=with_omp", "OMP=2"}
    assert module.DIMENSION == 1 and module.BOXSIZE is None
    assert "Alpha" in module.particle_dtype().names  # the option's fields exist...
    plain = build("-DONE_D_SHOCKTUBE -DOMP=2").module()
    assert set(plain.OPTIONS.split()) == {"ONE_D_SHOCKTUBE", "SYSTYPE=with_omp", "OMP=2"}
    assert "Alpha" not in plain.particle_dtype().names  # ...and only with the option


def test_run_records_options(build, tmp_path):
    b = build(VISC_BUILD)
    write_param(str(tmp_path), "shock_variable_alpha.param",
                **dict(SHOCKTUBE, OutputFileBase="shock_variable_alpha", MaxTime=0.02,
                       MinAlpha=0.1, ViscDecayLength=2.0))
    result = b.run("shock_variable_alpha.param", str(tmp_path))
    assert result.returncode == 0, result.stderr
    for k in (0, 1, 2):
        header = read_header(str(tmp_path / f"shock_variable_alpha_{k}.txt"))
        assert header["options"] == b.module().OPTIONS
        assert header["params"]["MinAlpha"] == "0.1"
        assert "alpha" in header["columns"].split()


# ---- a change of OPT forces a rebuild ----

def import_copy(lib, tag, tmp_path):
    """Import the freshly built extension from a copy: the dynamic loader would hand
    back an already loaded library of the same path instead of the rebuilt one."""
    so = glob.glob(os.path.join(lib, "sph", "_sph*.so"))
    assert len(so) == 1, so
    folder = tmp_path / f"import_{tag}"
    folder.mkdir()
    path = shutil.copy(so[0], folder)
    spec = importlib.util.spec_from_file_location(f"rebuild_{tag}._sph", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_changing_opt_rebuilds(tmp_path):
    base = tmp_path / "build"
    cmd = [sys.executable, "setup.py", "-q", "build", "--build-base", str(base),
           "--build-lib", str(base / "lib"), "--build-temp", str(base / "tmp")]
    options = []
    for tag, opt in (("a", "-DONE_D_SHOCKTUBE -DREDUCEVISC -DOMP=2"),
                     ("b", "-DONE_D_SHOCKTUBE -DOMP=2")):
        result = subprocess.run(cmd, cwd=ROOT, env=dict(os.environ, OPT=opt,
                                                        SYSTYPE="with_omp"),
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr
        options.append(import_copy(str(base / "lib"), tag, tmp_path).OPTIONS)
    assert "REDUCEVISC" in options[0].split()
    assert "REDUCEVISC" not in options[1].split()  # not the stale first build


# (what the flag is refused without or with, a build it takes, one it refuses)
PAIRED_FLAGS = {
    # REFRESH_SLEEPERS refreshes what individual steps leave asleep
    "refresh-needs-individual": ("INDIVIDUAL_TIMESTEPS", "REFRESH_SLEEPERS",
                                 "-DTHREE_D_SEDOV -DINDIVIDUAL_TIMESTEPS -DREFRESH_SLEEPERS",
                                 "-DTHREE_D_SEDOV -DREFRESH_SLEEPERS"),
    # WENDLAND_C4 and WENDLAND_C6 each choose the kernel: one build has one
    "one-kernel": ("WENDLAND_C4", "WENDLAND_C6", "-DTWO_D_KH -DWENDLAND_C6",
                   "-DTWO_D_KH -DWENDLAND_C4 -DWENDLAND_C6"),
}


@pytest.mark.parametrize("case", list(PAIRED_FLAGS))
def test_a_flag_refused_without_or_with_another_names_both_lines(case):
    first, second, taken, refused = PAIRED_FLAGS[case]
    assert second in parse_opt(taken)
    with pytest.raises(OptError) as info:
        parse_opt(refused)
    message = str(info.value)
    assert f"'OPT += -D{first}'" in message and f"'OPT += -D{second}'" in message


def test_iad_does_not_combine_with_gsph():
    """-DIAD replaces the kernel gradients of standard SPH's force, which GSPH does not
    use (it has gradients of its own): refused, saying so and naming both Makefile
    lines; with the other flags it builds."""
    assert "IAD" in parse_opt("-DTWO_D_KH -DREDUCEVISC -DAC -DWENDLAND_C4 -DIAD")
    assert "IAD" in parse_opt("-DTHREE_D_SEDOV -DIAD -DINDIVIDUAL_TIMESTEPS")
    with pytest.raises(OptError) as info:
        parse_opt("-DONE_D_SHOCKTUBE -DGSPH -DIAD")
    message = str(info.value)
    assert "gradients of its own" in message and "artificial viscosity" not in message
    assert "'OPT += -DGSPH'" in message and "'OPT += -DIAD'" in message
