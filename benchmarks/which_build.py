"""Which build for which scene, from the accuracy-against-speed runs.

    python benchmarks/which_build.py

Reads benchmarks/results/<scene>.csv and <scene>.meta.json (written by
benchmarks/accuracy_vs_speed.py, one run per scene) and writes, and prints,
benchmarks/results/which_build.md: per scene a table of
  (a) the slides' set: the plain set's parameter file at its own Ngrid,
  (b) the most accurate set at the largest Ngrid that every set of the run reached,
      and the most accurate row of the run at any Ngrid,
  (c) the cheapest set at the slides' set's error: the set whose ladder reaches the
      error of (a) in the fewest CPU seconds, its CPU seconds interpolated log-log
      between the two rungs that bracket that error (the first such pair along the
      ladder; a set whose smallest Ngrid is already as accurate is charged that rung's
      CPU, an upper bound).
Each row names the option set, its OPT line and its parameter file (whose OPT line
accuracy_vs_speed checks).  The error is the scene's chart's (ERROR_MEASURES).
"""
import argparse
import json
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

from accuracy_vs_speed import (ERROR_MEASURES, OPTION_NAMES, RESULTS, SCENES,  # noqa: E402
                               as_float, opt_line, parameter_file, read_csv)

OUT = os.path.join(RESULTS, "which_build.md")


def ladders(rows, key):
    """{option set: [(ngrid, error, cpu s, its text), ...] by Ngrid} of a run's rows;
    the text gives the spread of the repeats, against which CPU seconds compare."""
    sets = {}
    for r in rows:
        cpu = as_float(r, "cpu_s")
        spread = (f" ({as_float(r, 'cpu_min'):.3g}..{as_float(r, 'cpu_max'):.3g})"
                  if int(r["repeats"]) > 1 else "")
        sets.setdefault(r["options"], []).append(
            (int(r["ngrid"]), abs(as_float(r, key)), cpu, f"{cpu:.3g}{spread}"))
    return {o: sorted(v) for o, v in sets.items()}


def file_ngrid(scene, name):
    """The Ngrid of a parameter file of the scene's folder."""
    with open(os.path.join(ROOT, SCENES[scene]["folder"], name + ".param")) as f:
        return next(int(line.split()[1]) for line in f if line.split()[:1] == ["Ngrid"])


def cpu_to_reach(ladder, target):
    """(CPU s, Ngrid, exact) at which a ladder first reaches the error `target`:
    log-log interpolation between the bracketing rungs (exact False: the first rung
    already reaches it, its CPU an upper bound); None if it never does."""
    for k, (n, err, cpu, _) in enumerate(ladder):
        if err > target:
            continue
        if k == 0:
            return cpu, n, False
        n0, e0, c0, _ = ladder[k - 1]
        f = math.log(target / e0) / math.log(err / e0) if err != e0 else 1.0
        return (math.exp(math.log(c0) + f * math.log(cpu / c0)),
                math.exp(math.log(n0) + f * math.log(n / n0)), True)
    return None


def row(scene, role, options, ngrid, err, cpu):
    name = parameter_file(scene, options)
    return (role, options, f"`OPT += {opt_line(scene, name)}`",
            f"`{SCENES[scene]['folder']}/{name}.param`", ngrid, f"{err:.3g}", cpu)


def scene_rows(scene, sets):
    """The table rows (a), (b), (b'), (c) of a scene's ladders."""
    slides_n = file_ngrid(scene, parameter_file(scene, "plain"))
    slides = next(p for p in sets["plain"] if p[0] == slides_n)
    out = [row(scene, "(a) the slides' set", "plain", slides_n, slides[1], slides[3])]
    common = max(set.intersection(*({p[0] for p in v} for v in sets.values())))
    o, (n, e, _, c) = min(((o, p) for o, v in sets.items() for p in v if p[0] == common),
                          key=lambda x: x[1][1])
    out.append(row(scene, f"(b) most accurate at Ngrid {common}, the largest every set "
                   "reached", o, n, e, c))
    o, (n, e, _, c) = min(((o, p) for o, v in sets.items() for p in v), key=lambda x: x[1][1])
    out.append(row(scene, "(b') most accurate of the run, any Ngrid", o, n, e, c))
    reach = {o: cpu_to_reach(v, slides[1]) for o, v in sets.items()}
    o = min((o for o in reach if reach[o]), key=lambda o: reach[o][0])
    c, n, exact = reach[o]
    out.append(row(scene, "(c) cheapest to reach (a)'s error", o,
                   f"{n:.0f}" if exact else f"{n} (its smallest)", slides[1],
                   f"{c:.3g}" if exact else f"<= {c:.3g}"))
    return out, reach, noise_note(sets["plain"], slides_n, c)


def noise_note(ladder, ngrid, cpu):
    """A warning when (c)'s CPU seconds lie inside the spread of (a)'s repeats."""
    row = next(p for p in ladder if p[0] == ngrid)
    lo, hi = (float(v) for v in row[3].partition("(")[2].rstrip(")").split("..")) \
        if "(" in row[3] else (row[2], row[2])
    if lo <= cpu <= hi or cpu >= row[2]:
        return ("No set is measurably cheaper than (a): (c)'s CPU seconds are (a)'s own "
                "or inside the spread of its repeats.")
    return ""


def meta_line(scene):
    path = os.path.join(RESULTS, f"{scene}.meta.json")
    with open(path) as f:
        m = json.load(f)
    return (f"Run {m['started']} to {m['written']}, {m['cores']} cores {m['cpu']}, "
            f"{m['threads']} thread(s), {m['repeats']} repeat(s), load "
            f"{m['load_before']:.2f} before and {m['load_after']:.2f} at the end, commit "
            f"{m['commit']}: `{m['command']}`"
            + (f"; failed: {', '.join(m['failed'])}" if m["failed"] else "")
            + (f"; skipped: {'; '.join(m['skipped'])}" if m["skipped"] else ""))


def scene_section(scene):
    rows = read_csv(os.path.join(RESULTS, f"{scene}.csv"))
    key, label = ERROR_MEASURES[scene]
    sets = ladders(rows, key)
    table, reach, note = scene_rows(scene, sets)
    lines = [f"### {scene}", "",
             f"Error: {label} ({key}). (c) is the set that reaches the error of (a) in the "
             "fewest CPU seconds (user + sys), interpolated log-log in CPU seconds and "
             "Ngrid between the first two rungs of its ladder that bracket that error. "
             "CPU s of a measured row: median (min..max) of its repeats.",
             "", "| | option set | OPT line | parameter file | Ngrid | error | CPU s |",
             "|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in table]
    costs = ", ".join(f"{o} {v[0]:.3g}" + ("" if v[2] else " (upper bound)")
                      if v else f"{o} never"
                      for o, v in sorted(reach.items(), key=lambda x: OPTION_NAMES.index(x[0])))
    lines += ["", f"CPU s to reach (a)'s error, per set: {costs}. {note}".rstrip(), "",
              meta_line(scene), ""]
    return lines


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)
    lines = ["## Which build for which scene", "",
             "Written by `python benchmarks/which_build.py` from the runs of "
             "`benchmarks/accuracy_vs_speed.py` (one run per scene; CPU seconds compare "
             "within a scene's run only).", ""]
    for scene in SCENES:
        lines += scene_section(scene)
    text = "\n".join(lines)
    with open(OUT, "w") as f:
        f.write(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
