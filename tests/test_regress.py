"""sph.regress (`make regress`): the committed reference outputs of the slides' shock
tube sets reproduce bit for bit on a fresh build, and a changed output is reported with
its snapshot, column and size (absolute, relative, in L1 units); the exit statuses.

The builds are those of the other test files (tests/conftest.py's OPT strings), so a
whole test session compiles them once.  Every other option set is checked by
`python -m sph.regress --all-sets` (a build each).
"""
import lzma
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ONE_D_AC, PLAIN, ROOT
from sph import compare, regress, riemann
from sph.snapshot import read_snapshot


@pytest.fixture(autouse=True)
def variant_as_in_place(build, monkeypatch):
    """main() runs the in-place build (`make`); here the tests' plain shock tube build
    stands in for it, so the tests never depend on (or touch) the user's build.  The
    parameter files are named from the project folder, as `make regress PARAM=...`
    does."""
    monkeypatch.setattr(regress, "InPlace", lambda: build(PLAIN))
    monkeypatch.chdir(ROOT)


@pytest.mark.parametrize("opt", [PLAIN, ONE_D_AC])
def test_committed_references_reproduce_bit_for_bit(build, capsys, opt):
    scenes = {name: sorted(os.listdir(os.path.join(ROOT, name)))
              for name in regress.SCENE_FOLDERS.values()}
    assert regress.check_set(build(opt), []) == 0
    out = capsys.readouterr().out
    assert out.count("same bits") >= 2 and "DIFFERS" not in out, out
    # the short runs ran in a temporary folder
    assert scenes == {name: sorted(os.listdir(os.path.join(ROOT, name))) for name in scenes}


def test_references_record_build_and_parameters():
    path = os.path.join(regress.REFERENCES, "ONE_D_SHOCKTUBE", "shocktube_2.txt.xz")
    header = lzma.open(path, "rt").read().split("# columns")[0]
    assert "# options ONE_D_SHOCKTUBE SYSTYPE=with_omp OMP=2\n" in header
    assert "# param Ngrid 400\n" in header and "# param MaxTime 0.02\n" in header


def test_every_option_set_with_parameter_files_has_references():
    """One folder per option set (the KH scene reports its implicit PERIODIC=1.0)."""
    folders = os.listdir(regress.REFERENCES)
    assert len(folders) == len(regress.all_option_sets())
    assert {"ONE_D_SHOCKTUBE", "ONE_D_SHOCKTUBE+REDUCEVISC", "ONE_D_SHOCKTUBE+REDUCEVISC+AC",
            "TWO_D_KH+PERIODIC=1.0", "THREE_D_SEDOV"} <= set(folders)
    # small enough to keep in the repository, per option set since every new option
    # adds one: the short runs keep a snapshot or two of a few hundred particles
    # (2026-12-18: 13-50 kB a set, the largest the KH sets with three files)
    for folder in folders:
        path = os.path.join(regress.REFERENCES, folder)
        size = sum(os.path.getsize(os.path.join(path, name)) for name in os.listdir(path))
        assert size < 64_000, (folder, size)


def test_main_same_bits_exit_status_0(capsys):
    assert regress.main([]) == 0
    assert "shocktube_1.txt" in capsys.readouterr().out


def change_number(text, row, column, delta):
    """The snapshot text with the number in data row `row`, `column` raised by delta;
    and the old and new value and the row's x."""
    lines = text.split("\n")
    names = next(ln for ln in lines if ln.startswith("# columns")).split()[2:]
    first = next(k for k, ln in enumerate(lines) if not ln.startswith("#"))
    words = lines[first + row].split()
    old = float(words[names.index(column)])
    words[names.index(column)] = repr(old + delta)
    lines[first + row] = " ".join(words)
    return "\n".join(lines), old, float(words[names.index(column)]), float(words[0])


def changed_reference(tmp_path, monkeypatch, row, column, delta):
    """A copy of the plain tube's references in which snapshot 2 has the number in
    `row`, `column` raised by delta; returns the old and new value, the row's x and
    the changed file."""
    folder = tmp_path / "regress" / "ONE_D_SHOCKTUBE"
    shutil.copytree(os.path.join(regress.REFERENCES, "ONE_D_SHOCKTUBE"), folder)
    path = folder / "shocktube_2.txt.xz"
    text, old, new, x = change_number(lzma.open(path, "rt").read(), row, column, delta)
    with lzma.open(path, "wt") as f:
        f.write(text)
    monkeypatch.setattr(regress, "REFERENCES", str(tmp_path / "regress"))
    return old, new, x, path


@pytest.mark.parametrize("reference, column, exact", [
    ("TWO_D_KH+PERIODIC=1.0/kh_2.txt.xz", "vy", False),
    ("THREE_D_SEDOV/sedov_1.txt.xz", "rho", True),
])
def test_l1_units_where_the_scene_has_an_exact_solution(tmp_path, reference, column, exact):
    """Kelvin-Helmholtz has none: abs/rel only, and said so; Sedov has sph.sedov_exact."""
    path = os.path.join(regress.REFERENCES, reference)
    text = change_number(lzma.open(path, "rt").read(), 10, column, 1e-3)[0]
    changed = tmp_path / os.path.basename(path)[:-len(".xz")]
    changed.write_text(text)
    same, lines = regress.compare_snapshot(changed, path, tmp_path)
    assert not same
    assert any("no exact solution" in line for line in lines) is not exact
    assert any("L1(ref)" in line for line in lines) is exact
    row = next(line.split() for line in lines if line.split()[0] == column)
    assert float(row[1]) == pytest.approx(1e-3, rel=1e-6) and len(row) == (7 if exact else 4)


def unpacked(path, tmp_path):
    """(header, columns) of a compressed reference."""
    text = tmp_path / "unpacked.txt"
    text.write_bytes(lzma.open(path).read())
    return read_snapshot(text)


def exact_l1(header, cols, column):
    """The L1 error against sph.riemann at the snapshot's time, with sph.compare's
    l1_1d."""
    x = np.linspace(-0.5, 0.5, 20001)
    tube = riemann.SHOCKTUBE
    rho, v, p = riemann.sample(x, float(header["time"]), tube["left"], tube["right"],
                               tube["gamma"])
    return compare.l1_1d(cols, {"x": x, "rho": rho, "v": v, "P": p})[column]


def test_one_changed_number_is_reported(tmp_path, monkeypatch, capsys):
    old, new, x, path = changed_reference(tmp_path, monkeypatch, row=120, column="rho",
                                          delta=1e-3)
    header, cols = unpacked(path, tmp_path)
    assert regress.main([]) == 1
    out = capsys.readouterr().out
    assert "shocktube_1.txt          same bits" in out
    report = out.split("shocktube_2.txt")[1]
    assert report.split()[0] == "DIFFERS"
    rows = {line.split()[0]: line.split() for line in report.splitlines()[1:] if line.strip()}
    assert rows["column"][1:] == ["max|diff|", "rel", "at", "x", "L1(ref)", "diff/L1",
                                  "L1(new)"]
    for name in ("x", "v", "u", "P", "h", "A"):
        assert rows[name][1] == "same", rows[name]
    _, diff, rel, at, l1_ref, units, l1_new = rows["rho"]
    assert float(diff) == pytest.approx(new - old, rel=1e-3)
    assert float(rel) == pytest.approx((new - old) / cols["rho"].max(), rel=1e-2)
    assert float(at) == pytest.approx(x, abs=1e-4)
    assert float(l1_ref) == pytest.approx(exact_l1(header, cols, "rho"), rel=1e-3)
    assert float(units) == pytest.approx((new - old) / float(l1_ref), rel=1e-2)
    # one particle of the ~125 in the window |x| <= 0.25, off by 1e-3: L1 moves by ~8e-6
    assert 0 < abs(float(l1_new) - float(l1_ref)) < 2e-5


def test_no_reference_outputs_says_how_to_make_them(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(regress, "REFERENCES", str(tmp_path))
    assert regress.main([]) == 2
    err = capsys.readouterr().err
    assert "no reference outputs for this build's options ONE_D_SHOCKTUBE" in err
    assert "make regress-update" in err


def test_update_writes_the_references_that_then_compare_same(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(regress, "REFERENCES", str(tmp_path))
    assert regress.main(["--update", "shocktube/shocktube.param"]) == 0
    written = sorted(os.listdir(tmp_path / "ONE_D_SHOCKTUBE"))
    assert written == ["shocktube_1.txt.xz", "shocktube_2.txt.xz"]
    for name in written:  # the committed snapshots, reproduced
        assert regress.read_reference(tmp_path / "ONE_D_SHOCKTUBE" / name) == \
            regress.read_reference(os.path.join(ROOT, "tests", "regress", "ONE_D_SHOCKTUBE", name))
    assert regress.main(["shocktube/shocktube.param"]) == 0


@pytest.mark.parametrize("argv, phrase", [
    (["--no-such-option"], "unrecognized arguments"),
    (["--all-sets", "shocktube/shocktube.param"], "name no PARAMFILE"),
    (["kh/kh.param"], "needs a build with -DTWO_D_KH"),
    (["shocktube/shock_ac.param"], "needs a build with -DREDUCEVISC -DAC"),
    (["shocktube/missing.param"], "does not exist"),
])
def test_bad_usage_exit_status_2(capsys, argv, phrase):
    assert regress.main(argv) == 2
    assert phrase in capsys.readouterr().err


def test_help_needs_no_build():
    code = ("import sys; from sph.regress import main; status = main(['--help']); "
            "assert 'sph._sph' not in sys.modules; sys.exit(status)")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                            text=True, env=dict(os.environ, PYTHONPATH=ROOT))
    assert result.returncode == 0, result.stderr
    assert "--all-sets" in result.stdout and "Exit status" in result.stdout
