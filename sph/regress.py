"""Regression check: have the outputs changed, and by how much?

    python -m sph.regress [PARAMFILE ...]             make regress [PARAM=...]
    python -m sph.regress --update [PARAMFILE ...]    make regress-update [PARAM=...]
    python -m sph.regress [--update] --all-sets

Reruns short versions of the scene's parameter files made for the in-place build's
options (`make`) -- or the PARAMFILEs named -- in a temporary folder, and compares each
kept snapshot with the reference outputs of the build's option set in
tests/regress/<option set>/ (xz-compressed snapshots, whose headers record the build
options and parameters that made them).  A snapshot is "same bits" when it is byte for byte
the reference (the thread count and SYSTYPE aside: they never change the bits).
Otherwise each column gets its largest difference, absolute and relative to the
column's largest value, and, where the scene has an exact solution (the shock tube:
sph.riemann; Sedov: sph.sedov_exact, at the snapshot's time), that difference in units
of the reference snapshot's L1 error, with the L1 errors of both snapshots (the L1 of
sph.compare).

--update writes the references of this build's option set; --all-sets compiles every
option set that has parameter files through sph.variants (tests/.builds) and checks, or
with --update remakes, each.

Exit status: 0 every snapshot same bits (or references written), 1 something differs
(or a run failed), 2 bad usage or nothing to compare with (no build, a parameter file
the build refuses, no reference outputs for this build's options).
"""
import argparse
import glob
import lzma
import os
import sys
import tempfile

import numpy as np

from . import compare, riemann, sedov_exact
from .buildopts import OptError, parse_opt
from .core import BuildMissing, load, option_set, scene_of
from .params import ParamError, read_params, write_params
from .run import physics_options
from .snapshot import SnapshotError, atomic_file, read_snapshot
from .variants import ROOT, Build, built

REFERENCES = os.path.join(ROOT, "tests", "regress")
SCENE_FOLDERS = {"ONE_D_SHOCKTUBE": "shocktube", "TWO_D_KH": "kh", "THREE_D_SEDOV": "sedov"}
# the slides' nine runs; every other parameter file says what it needs in its first
# comment line, "% build: OPT += -D..."
SLIDES = {
    "shocktube/shocktube.param": "-DONE_D_SHOCKTUBE",
    "shocktube/shock_variable_alpha.param": "-DONE_D_SHOCKTUBE -DREDUCEVISC",
    "shocktube/shock_ac.param": "-DONE_D_SHOCKTUBE -DREDUCEVISC -DAC",
    "kh/kh.param": "-DTWO_D_KH",
    "kh/kh2.param": "-DTWO_D_KH -DREDUCEVISC",
    "kh/kh3.param": "-DTWO_D_KH -DREDUCEVISC -DAC",
    "sedov/sedov.param": "-DTHREE_D_SEDOV",
    "sedov/sedov2.param": "-DTHREE_D_SEDOV -DREDUCEVISC",
    "sedov/sedov3.param": "-DTHREE_D_SEDOV -DREDUCEVISC -DAC",
}
BUILD_LINE = "% build: OPT +="
# the thread count of the --all-sets builds: the tests' (tests/conftest.py), so that
# both use the same folders in tests/.builds
THREADS = "-DOMP=2"
# Short runs: the file's own settings, shorter and (in 2-D and 3-D) smaller, so that a
# file takes seconds; and the snapshots kept as references (snapshot 0 is the initial
# state, which every later one depends on).  Sizes, xz-compressed: a tube snapshot
# ~9 KB, KH at Ngrid 24 15-25 KB (at 32: 50 KB), Sedov at 8^3 11-25 KB (at 12^3: 42 KB,
# at 16^3: 93 KB), so that the references of every option set, some twenty, stay a
# few hundred KB.
SHORT_RUNS = {
    "ONE_D_SHOCKTUBE": ({"MaxTime": 0.02, "DtOutput": 0.01}, (1, 2)),
    "TWO_D_KH": ({"Ngrid": 24, "MaxTime": 0.2, "DtOutput": 0.1}, (2,)),
    "THREE_D_SEDOV": ({"Ngrid": 8, "MaxTime": 0.01, "DtOutput": 0.01}, (1,)),
}
COMPRESSION = {"preset": 9 | lzma.PRESET_EXTREME}  # xz: no time stamp, same bits same file
SUFFIX = ".xz"
EXACT_POINTS = 20001  # of the exact solution the snapshots are interpolated on


class UsageError(Exception):
    """Nothing can be compared: exit status 2 with this message."""


# --- which parameter files, which option set -------------------------------------------

def declared_opt(path):
    """The OPT flags a parameter file is for: the slides' table, else its build line."""
    if not os.path.isfile(path):
        raise UsageError(f"parameter file {path} does not exist")
    relative = os.path.relpath(os.path.abspath(path), ROOT)
    if relative in SLIDES:
        return SLIDES[relative]
    with open(path) as f:
        first = f.readline()
    if not first.startswith(BUILD_LINE):
        raise UsageError(f"{path} has no first line '{BUILD_LINE} -D...' saying which "
                         "build it is for")
    words = first[len(BUILD_LINE):].split()
    flags = []
    for word in words:
        if not word.startswith("-D"):
            break  # the comment after the flags
        flags.append(word)
    return " ".join(flags)


def declared_names(path):
    return set(parse_opt(declared_opt(path)))


def scene_files(scene):
    return sorted(glob.glob(os.path.join(ROOT, SCENE_FOLDERS[scene], "*.param")))


def refusal(path, options):
    """Why the build with `options` cannot run the file (None when it can): the file
    needs flags the build lacks, or read_params refuses it."""
    declared = declared_opt(path)
    missing = [name for name in parse_opt(declared) if name not in option_set(options)]
    if missing:
        return (f"{path} needs a build with {' '.join('-D' + m for m in missing)} (it is "
                f"for OPT += {declared}; this build is {options}): change the OPT lines "
                "of the Makefile and run make")
    try:
        read_params(path, option_set(options))
    except ParamError as err:
        return str(err)
    return None


def runnable_files(options):
    """The scene's parameter files made most closely for a build with `options`: of
    those it runs, the ones that leave the fewest of its flags undeclared (on an
    individual-step build shock_ac_it.param, not also shock_ac.param; on a plain
    tube build with -DWENDLAND_C4, which no file declares, shocktube.param)."""
    flags = option_set(" ".join(physics_options(options)))
    fits = [p for p in scene_files(scene_of(options)) if refusal(p, options) is None]
    undeclared = {p: len(flags - declared_names(p)) for p in fits}
    return [p for p in fits if undeclared[p] == min(undeclared.values())]


def all_option_sets():
    """The OPT string of every option set that has parameter files, in file order."""
    sets = []
    for scene in SCENE_FOLDERS:
        for path in scene_files(scene):
            opt = f"{declared_opt(path)} {THREADS}"
            if opt not in sets:
                sets.append(opt)
    return sets


def set_key(options):
    """The folder name of an option set: its build options but the thread count and
    SYSTYPE (which never change the bits), e.g. ONE_D_SHOCKTUBE+REDUCEVISC+AC."""
    physics = set(physics_options(options))
    return "+".join(w for w in options.split() if w in physics)


def reference_folder(options):
    return os.path.join(REFERENCES, set_key(options))


# --- builds and short runs -------------------------------------------------------------

class InPlace(Build):
    """The build `make` made in sph/, used the way sph.variants uses its builds (a
    parameter file runs with its library folder first on the path); never compiled
    here."""

    def __init__(self):
        self.lib = ROOT

    def module(self):
        return load()


def short_params(path, options):
    """The file's parameters with the short run's changes, and the snapshots kept."""
    changes, kept = SHORT_RUNS[scene_of(options)]
    values = read_params(path, option_set(options))
    values.update(changes)
    return values, kept


def short_run(build, path, options, folder):
    """Run the short version of `path` in `folder`: the kept snapshots' names, and the
    run's error text (None when it finished)."""
    values, kept = short_params(path, options)
    write_params(os.path.join(folder, os.path.basename(path)), values)
    result = build.run(os.path.basename(path), cwd=folder)
    names = [f"{values['OutputFileBase']}_{k}.txt" for k in kept]
    if result.returncode != 0:
        return names, result.stderr.strip() or f"exit status {result.returncode}"
    return names, None


def short_description(options):
    return ", ".join(f"{k} {v:g}" for k, v in SHORT_RUNS[scene_of(options)][0].items())


def shown(path):
    return os.path.relpath(path, ROOT)


# --- comparing one snapshot ------------------------------------------------------------

def without_thread_words(text):
    """A snapshot's bytes with its '# options' line cut to the physics options."""
    lines = text.split(b"\n")
    for k, line in enumerate(lines):
        if not line.startswith(b"#"):
            break
        if line.startswith(b"# options "):
            words = physics_options(line[len(b"# options "):].decode())
            lines[k] = b"# options " + " ".join(words).encode()
    return b"\n".join(lines)


def header_changes(new, ref):
    """'step 31 -> 30' notes for the header values that differ."""
    notes = [f"{key} {ref.get(key)} -> {new.get(key)}" for key in ("time", "step", "columns")
             if new.get(key) != ref.get(key)]
    for key in sorted(set(new["params"]) | set(ref["params"])):
        if new["params"].get(key) != ref["params"].get(key):
            notes.append(f"{key} {ref['params'].get(key)} -> {new['params'].get(key)}")
    return notes


def exact_l1(header, cols):
    """{column: L1} of a snapshot against the scene's exact solution at its time, as
    sph.compare computes it; None in 2-D (Kelvin-Helmholtz has no exact solution)."""
    t = float(header["time"])
    params = {k: float(v) for k, v in header["params"].items() if k != "OutputFileBase"}
    dim = compare.dimension(cols)
    if dim == 2 or not t > 0:
        return None
    if dim == 1:
        return compare.l1_1d(cols, exact_tube(t, params))
    exact, r_s = exact_sedov(t, params)
    return compare.radial_errors(cols, exact, r_s)


def exact_tube(t, params):
    """sph.riemann's solution of the snapshot's shock tube (its states) at time t."""
    x = np.linspace(-0.5, 0.5, EXACT_POINTS)
    left = (params.get("LeftDensity", 1.0), 0.0, params.get("LeftPressure", 1.0))
    right = (params.get("RightDensity", 0.25), 0.0, params.get("RightPressure", 0.1))
    rho, v, p = riemann.sample(x, t, left, right, params["Gamma"])
    return {"x": x, "rho": rho, "v": v, "P": p}


def exact_sedov(t, params):
    """sph.sedov_exact's blast of the snapshot's energy at time t, out to 1.2 r_s."""
    energy, gamma = params.get("BlastEnergy", 1.0), params["Gamma"]
    r_s = sedov_exact.shock_radius(t, E=energy, gamma=gamma)
    r = np.linspace(0.0, compare.RADIAL_EXTENT * r_s, EXACT_POINTS)
    rho, vr, p = sedov_exact.profile(r, t, E=energy, gamma=gamma)
    return {"r": r, "rho": rho, "vr": vr, "P": p}, r_s


def table_head(coord, with_l1):
    head = f"      {'column':8s} {'max|diff|':>10s} {'rel':>9s} {'at ' + coord:>10s}"
    return head + (f" {'L1(ref)':>10s} {'diff/L1':>9s} {'L1(new)':>10s}" if with_l1 else "")


def column_line(name, new, ref, coord, l1_ref, l1_new):
    """One column's largest difference: absolute, relative to the column's largest
    value, where (x, or r in 3-D), and in units of the reference's L1 error."""
    diff = np.abs(new - ref)
    if not np.any(diff):
        return f"      {name:8s} {'same':>10s}"
    i = int(np.argmax(diff))
    scale = np.max(np.abs(ref))
    rel = diff[i] / scale if scale > 0 else np.inf
    line = f"      {name:8s} {diff[i]:10.3e} {rel:9.2e} {coord[i]:10.4g}"
    if l1_ref and name in l1_ref:
        line += f" {l1_ref[name]:10.3e} {diff[i] / l1_ref[name]:9.2e} {l1_new[name]:10.3e}"
    return line


def rows(cols):
    return len(next(iter(cols.values())))


def differences(new_path, ref_path):
    """Report lines of how the new snapshot differs from the (unpacked) reference."""
    new_header, new_cols = read_snapshot(new_path)
    ref_header, ref_cols = read_snapshot(ref_path)
    notes = header_changes(new_header, ref_header)
    lines = ["      header: " + "; ".join(notes)] if notes else []
    if list(new_cols) != list(ref_cols) or rows(new_cols) != rows(ref_cols):
        return lines + [f"      {rows(new_cols)} rows of {' '.join(new_cols)} against "
                        f"{rows(ref_cols)} of {' '.join(ref_cols)}: no row-by-row "
                        "comparison"]
    l1_ref, l1_new = exact_l1(ref_header, ref_cols), exact_l1(new_header, new_cols)
    if l1_ref is None:
        lines.append("      no exact solution for this scene: differences in absolute and "
                     "relative terms only")
    coord = "r" if "r" in ref_cols else "x"
    return lines + [table_head(coord, l1_ref is not None)] + [
        column_line(name, new_cols[name], ref, ref_cols[coord], l1_ref, l1_new)
        for name, ref in ref_cols.items()]


def compare_snapshot(new_path, ref_path, workdir):
    """(same bits?, report lines) of a new snapshot against its compressed reference."""
    with open(new_path, "rb") as f:
        new_text = f.read()
    ref_text = read_reference(ref_path)
    if without_thread_words(new_text) == without_thread_words(ref_text):
        return True, []
    unpacked = os.path.join(workdir, "reference_" + os.path.basename(new_path))
    with open(unpacked, "wb") as f:
        f.write(ref_text)
    return False, differences(new_path, unpacked)


# --- one option set --------------------------------------------------------------------

def chosen_files(paths, options):
    """The named parameter files (each checked against the build), or every file of
    the scene that the build runs."""
    for path in paths:
        reason = refusal(path, options)
        if reason:
            raise UsageError(reason)
    chosen = paths or runnable_files(options)
    if not chosen:
        raise UsageError(f"no parameter file in {SCENE_FOLDERS[scene_of(options)]}/ runs "
                         f"on this build ({options})")
    return chosen


def no_references(options, folder, all_sets):
    make = "python -m sph.regress --update --all-sets" if all_sets else "make regress-update"
    return UsageError(f"no reference outputs for this build's options {set_key(options)} "
                      f"({shown(folder)} does not exist): make them with `{make}`")


def check_set(build, paths, all_sets=False):
    """Compare the short runs of the build with its option set's references; returns
    the exit status."""
    options = build.module().OPTIONS
    folder = reference_folder(options)
    files = chosen_files(paths, options)
    if not os.path.isdir(folder):
        raise no_references(options, folder, all_sets)
    print(f"regress: build {options}; references {shown(folder)}; short runs: "
          f"{short_description(options)}")
    return max(check_file(build, path, options, folder) for path in files)


def check_file(build, path, options, folder):
    print(shown(os.path.abspath(path)))
    with tempfile.TemporaryDirectory(prefix="sph-regress-") as tmp:
        names, error = short_run(build, path, options, tmp)
        if error:
            print(f"  the run failed:\n{error}")
            return 1
        status = 0
        for name in names:
            reference = os.path.join(folder, name + SUFFIX)
            if not os.path.exists(reference):
                print(f"  {name:24s} no reference output {shown(reference)}: make it "
                      "with `make regress-update`")
                status = 2
                continue
            same, lines = compare_snapshot(os.path.join(tmp, name), reference, tmp)
            print(f"  {name:24s} {'same bits' if same else 'DIFFERS'}")
            for line in lines:
                print(line)
            status = max(status, 0 if same else 1)
    return status


def update_set(build, paths, all_sets=False):
    """Write the references of the build's option set from its short runs: of the
    named files, or of every file of the scene it runs (and remove the folder's
    others)."""
    options = build.module().OPTIONS
    folder = reference_folder(options)
    files = chosen_files(paths, options)
    os.makedirs(folder, exist_ok=True)
    print(f"regress: build {options}; writing {shown(folder)}; short runs: "
          f"{short_description(options)}")
    written = [update_file(build, path, options, folder) for path in files]
    if None in written:
        return 1
    if not paths:
        kept = {name for names in written for name in names}
        for stale in glob.glob(os.path.join(folder, "*.txt" + SUFFIX)):
            if os.path.basename(stale) not in kept:
                os.unlink(stale)
                print(f"  removed {shown(stale)}")
    return 0


def update_file(build, path, options, folder):
    """The names of the references written (None if the run failed).  A reference
    that holds the same snapshot already is left as it is: another xz version may
    compress the same bytes differently."""
    print(shown(os.path.abspath(path)))
    with tempfile.TemporaryDirectory(prefix="sph-regress-") as tmp:
        names, error = short_run(build, path, options, tmp)
        if error:
            print(f"  the run failed, no reference written:\n{error}")
            return None
        for name in names:
            with open(os.path.join(tmp, name), "rb") as f:
                text = f.read()
            target = os.path.join(folder, name + SUFFIX)
            if os.path.exists(target) and read_reference(target) == text:
                print(f"  unchanged {shown(target)}")
                continue
            with atomic_file(target, "wb") as f:
                f.write(lzma.compress(text, **COMPRESSION))
            print(f"  wrote {shown(target)}")
    return [name + SUFFIX for name in names]


def read_reference(path):
    with lzma.open(path, "rb") as f:
        return f.read()


def every_set(action):
    """`action` on each option set that has parameter files, compiled by
    sph.variants; a set without references does not stop the others."""
    status = 0
    for opt in all_option_sets():
        print(f"regress: compiling OPT='{opt}' (sph.variants, tests/.builds)", flush=True)
        try:
            status = max(status, action(built(opt), [], all_sets=True))
        except UsageError as err:
            print(f"regress: {err}")
            status = 2
    return status


# --- command line ----------------------------------------------------------------------

def parser():
    p = argparse.ArgumentParser(prog="sph regress", description=__doc__.split(
        "\n\n")[0], epilog=__doc__.split("\n\n", 2)[2],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paramfiles", nargs="*", metavar="PARAMFILE",
                   help="only these parameter files (default: every file of the scene "
                        "the build runs)")
    p.add_argument("--update", action="store_true",
                   help="write the reference outputs instead of comparing with them")
    p.add_argument("--all-sets", action="store_true",
                   help="every option set that has parameter files, each compiled by "
                        "sph.variants (not the in-place build)")
    return p


def main(argv=None):
    """Command line entry point; returns the exit status (0 same bits, 1 differs, 2
    bad usage or nothing to compare with)."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as done:  # --help (0) or a bad argument (2, message printed)
        return done.code
    action = update_set if args.update else check_set
    try:
        if args.all_sets:
            if args.paramfiles:
                raise UsageError("--all-sets runs every set's own files: name no PARAMFILE")
            return every_set(action)
        return action(InPlace(), args.paramfiles)
    except (UsageError, BuildMissing, ParamError, OptError, SnapshotError, OSError,
            RuntimeError) as err:
        print(f"regress: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
