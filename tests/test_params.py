"""Parameter files (sph.params): the slides' files read, every mistake is named.

DESIGN.md: a missing key, an unknown key, a key given twice, or a value of the wrong
type is an error that names the file, the line and the key; keys of an OPT flag are
required with that flag and rejected, naming the flag, without it.
"""
import os
import re

import pytest

from conftest import ROOT, SHOCKTUBE, write_param
from sph.params import ParamError, read_params

PLAIN = {"ONE_D_SHOCKTUBE"}
VISC = {"ONE_D_SHOCKTUBE", "REDUCEVISC"}
VISC_AC = {"ONE_D_SHOCKTUBE", "REDUCEVISC", "AC"}
VISC_KEYS = dict(MinAlpha=0.1, ViscDecayLength=2.0)
AC_KEYS = dict(ArtBulkCondConst=1.0)


def write_lines(tmp_path, lines, name="test.param"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def shocktube_lines(**changes):
    """The slides' shocktube.param as lines, with values replaced (None drops a key)."""
    values = dict(SHOCKTUBE, **changes)
    return [f"{key} {value}" for key, value in values.items() if value is not None]


def error(path, options=PLAIN):
    with pytest.raises(ParamError) as info:
        read_params(path, options)
    return str(info.value)


def names_line(message, path, line, key):
    """The message names the file, the line number and the key."""
    assert path in message, message
    assert re.search(rf"\bline {line}\b", message), message
    assert key in message, message


def test_slides_shocktube_param_reads():
    path = os.path.join(ROOT, "shocktube", "shocktube.param")
    params = read_params(path, PLAIN)
    assert params == {"OutputFileBase": "shocktube", "Ngrid": 400,
                      "Gamma": 1.666666666666667, "ArtBulkViscConst": 1.0,
                      "CourantFac": 0.25, "BegTime": 0.0, "MaxTime": 0.1,
                      "DtOutput": 0.01, "Nngb": 5.0,
                      # optional keys, filled with the course's states
                      "LeftDensity": 1.0, "LeftPressure": 1.0, "RightDensity": 0.25,
                      "RightPressure": 0.1}
    assert type(params["Ngrid"]) is int and type(params["Nngb"]) is float


@pytest.mark.parametrize("name,options", [
    ("shock_variable_alpha.param", VISC), ("shock_ac.param", VISC_AC)])
def test_slides_option_files_read(name, options):
    params = read_params(os.path.join(ROOT, "shocktube", name), options)
    assert set(VISC_KEYS) <= set(params)
    assert ("ArtBulkCondConst" in params) == ("AC" in options)


def test_nngb_accepts_a_real(tmp_path):
    params = read_params(write_param(str(tmp_path), "a.param", **dict(SHOCKTUBE, Nngb=4.28)),
                         PLAIN)
    assert params["Nngb"] == 4.28


def test_comments_are_ignored(tmp_path):
    lines = ["% the slides' shock tube", "# a comment line", "", "   "]
    lines += [f"{line}   % trailing comment" if k % 2 else f"{line} # trailing"
              for k, line in enumerate(shocktube_lines(Ngrid=None))]
    lines += ["Ngrid 200%glued to the value", "%Ngrid 800", "#Gamma 1.4",
              "% Unknown key with many words"]
    params = read_params(write_lines(tmp_path, lines), PLAIN)
    assert params["Ngrid"] == 200 and params["Gamma"] == 1.666666666666667
    assert params["OutputFileBase"] == "shocktube"


def test_missing_key(tmp_path):
    path = write_lines(tmp_path, shocktube_lines(CourantFac=None))
    message = error(path)
    assert path in message and "CourantFac" in message and "missing" in message


def test_unknown_key(tmp_path):
    path = write_lines(tmp_path, shocktube_lines() + ["TimeStepFac 0.1"])
    names_line(error(path), path, 10, "TimeStepFac")


def test_key_twice(tmp_path):
    path = write_lines(tmp_path, shocktube_lines() + ["Gamma 1.4"])
    message = error(path)
    names_line(message, path, 10, "Gamma")
    assert "line 3" in message  # and where it was first given


@pytest.mark.parametrize("key,value", [
    ("Ngrid", "400.5"), ("Ngrid", "four"), ("Gamma", "abc"), ("CourantFac", "nan"),
    ("MaxTime", "inf"), ("Nngb", "5,0")])
def test_wrong_type(tmp_path, key, value):
    path = write_lines(tmp_path, shocktube_lines(**{key: value}))
    line = list(SHOCKTUBE).index(key) + 1
    message = error(path)
    names_line(message, path, line, key)
    assert value in message


def test_line_with_three_words(tmp_path):
    lines = shocktube_lines()
    lines[4] = "CourantFac 0.25 0.5"
    path = write_lines(tmp_path, lines)
    names_line(error(path), path, 5, "CourantFac")


def test_line_with_one_word(tmp_path):
    path = write_lines(tmp_path, shocktube_lines(Nngb=None) + ["Nngb"])
    names_line(error(path), path, 9, "Nngb")


@pytest.mark.parametrize("key,value", [
    ("CourantFac", 0), ("CourantFac", -0.1), ("Gamma", 1), ("Gamma", 0.5), ("Ngrid", 1),
    ("Ngrid", -400), ("DtOutput", 0), ("Nngb", 1), ("ArtBulkViscConst", -1)])
def test_out_of_range(tmp_path, key, value):
    path = write_lines(tmp_path, shocktube_lines(**{key: value}))
    names_line(error(path), path, list(SHOCKTUBE).index(key) + 1, key)


# Issue 14: where a value stops being a choice and becomes a typo.  Each bound is
# accepted, the value just beyond it refused naming the key and the range; the
# stress matrix's deliberate cases (CourantFac 2, Gamma 1666, ArtBulkCondConst 100)
# stay accepted, so that they still reach the run's own checks.
RANGES = [  # key, options, largest accepted, refused, phrase of the range
    ("Gamma", PLAIN, 1e4, 1.666666666666667e300, "(1, 10000]"),
    ("Gamma", PLAIN, 1666.666666666667, 1e5, "(1, 10000]"),
    ("ArtBulkViscConst", PLAIN, 10.0, 1e300, "[0, 10]"),
    ("CourantFac", PLAIN, 2.0, 1e3, "(0, 2]"),
    ("DtOutput", PLAIN, 0.1, 1e11, "(0, 1e+10]"),
    ("BegTime", PLAIN, -1e10, -1e300, "[-1e+10, 1e+10]"),
    ("LeftDensity", PLAIN, 1e12, 1e300, "[1e-12, 1e+12]"),
    ("RightPressure", PLAIN, 1e-12, 1e-300, "[1e-12, 1e+12]"),
    ("MinAlpha", VISC, 1.0, -0.1, "[0, 10]"),
    ("ViscDecayLength", VISC, 100.0, 1e3, "(0, 100]"),
    ("ArtBulkCondConst", VISC_AC, 100.0, 1e3, "[0, 100]"),
]


@pytest.mark.parametrize("key,options,accepted,refused,phrase", RANGES)
def test_ranges(tmp_path, key, options, accepted, refused, phrase):
    extra = {**(VISC_KEYS if "REDUCEVISC" in options else {}),
             **(AC_KEYS if "AC" in options else {})}
    if key == "BegTime":  # BegTime -1e10 to 0.1 with outputs every 0.01 are too many
        extra["DtOutput"] = 1e9
    ok = write_lines(tmp_path, shocktube_lines(**{**extra, key: accepted}), "ok.param")
    assert read_params(ok, options)[key] == accepted
    lines = shocktube_lines(**{**extra, key: refused})
    bad = write_lines(tmp_path, lines, "bad.param")
    message = error(bad, options)
    line = next(k for k, text in enumerate(lines, 1) if text.startswith(key + " "))
    names_line(message, bad, line, key)
    assert phrase in message, message


@pytest.mark.parametrize("options,ngrid,nngb,phrase", [
    (PLAIN, 400, 101, "more than 100"), (PLAIN, 10 ** 8 + 1, 5, "Ngrid <= 100000000"),
    ({"TWO_D_KH"}, 128, 501, "more than 500"), ({"TWO_D_KH"}, 32770, 20, "Ngrid <= 32768"),
    ({"THREE_D_SEDOV"}, 32, 1001, "more than 1000"),
    ({"THREE_D_SEDOV"}, 1026, 48, "Ngrid <= 1024")])
def test_neighbour_and_particle_counts_per_dimension(tmp_path, options, ngrid, nngb, phrase):
    path = write_lines(tmp_path, shocktube_lines(
        Ngrid=ngrid, Nngb=nngb, **({} if "ONE_D_SHOCKTUBE" in options else
                                   dict(LeftDensity=None, LeftPressure=None,
                                        RightDensity=None, RightPressure=None))))
    key = "Nngb" if nngb > 50 else "Ngrid"
    names_line(error(path, options), path, list(SHOCKTUBE).index(key) + 1, key)
    assert phrase in error(path, options)


@pytest.mark.parametrize("beg,end", [(0.1, 0.1), (0.2, 0.1)])
def test_maxtime_after_begtime(tmp_path, beg, end):
    path = write_lines(tmp_path, shocktube_lines(BegTime=beg, MaxTime=end))
    message = error(path)
    names_line(message, path, list(SHOCKTUBE).index("MaxTime") + 1, "MaxTime")
    assert "BegTime" in message


@pytest.mark.parametrize("keys,options,flag", [
    (VISC_KEYS, PLAIN, "REDUCEVISC"), (AC_KEYS, VISC, "AC"),
    (dict(VISC_KEYS, **AC_KEYS), PLAIN, "REDUCEVISC")])
def test_option_keys_rejected_without_the_flag(tmp_path, keys, options, flag):
    path = write_lines(tmp_path, shocktube_lines()
                       + [f"{k} {v}" for k, v in keys.items()])
    message = error(path, options)
    names_line(message, path, 10, next(iter(keys)))
    assert f"-D{flag}" in message


@pytest.mark.parametrize("present,options,missing,flag", [
    ({}, VISC, "MinAlpha", "REDUCEVISC"),
    (dict(MinAlpha=0.1), VISC, "ViscDecayLength", "REDUCEVISC"),
    (VISC_KEYS, VISC_AC, "ArtBulkCondConst", "AC")])
def test_option_keys_required_with_the_flag(tmp_path, present, options, missing, flag):
    path = write_lines(tmp_path, shocktube_lines()
                       + [f"{k} {v}" for k, v in present.items()])
    message = error(path, options)
    assert path in message and missing in message and f"-D{flag}" in message


def test_option_keys_accepted_with_the_flag(tmp_path):
    path = write_lines(tmp_path, shocktube_lines()
                       + [f"{k} {v}" for k, v in dict(VISC_KEYS, **AC_KEYS).items()])
    params = read_params(path, VISC_AC)
    assert params["MinAlpha"] == 0.1 and params["ArtBulkCondConst"] == 1.0


def test_missing_file(tmp_path):
    path = str(tmp_path / "nothing.param")
    assert path in error(path)


# ---- the command line, with a real build ----

PLAIN_BUILD = "-DONE_D_SHOCKTUBE -DOMP=2"


def one_line_error(result):
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr, result.stderr
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_cli_missing_parameter_file(build, tmp_path):
    result = build(PLAIN_BUILD).run("nothing.param", str(tmp_path))
    assert result.returncode == 2, result.stderr
    assert "nothing.param" in one_line_error(result)


def test_cli_bad_parameter_file(build, tmp_path):
    write_lines(tmp_path, shocktube_lines(Gamma="abc"), "shocktube.param")
    result = build(PLAIN_BUILD).run("shocktube.param", str(tmp_path))
    assert result.returncode == 2, result.stderr
    names_line(one_line_error(result), "shocktube.param", 3, "Gamma")


def test_cli_kh_file_on_a_1d_build(build, tmp_path):
    with open(os.path.join(ROOT, "kh", "kh.param")) as f:
        (tmp_path / "kh.param").write_text(f.read())
    result = build(PLAIN_BUILD).run("kh.param", str(tmp_path))
    assert result.returncode == 2, result.stderr
    message = one_line_error(result)
    assert "kh.param" in message
    assert "OPT += -DTWO_D_KH" in message and "OPT += -DONE_D_SHOCKTUBE" in message
    assert not list(tmp_path.glob("kh_*.txt"))  # stopped before any output


def test_optional_scene_keys(tmp_path):
    path = write_lines(tmp_path, shocktube_lines(RightPressure="1e-5"))
    assert read_params(path, PLAIN)["RightPressure"] == 1e-5
    # the shock tube's states are not keys of a Sedov build
    message = error(path, {"THREE_D_SEDOV"})
    assert "RightPressure" in message and "-DONE_D_SHOCKTUBE" in message
