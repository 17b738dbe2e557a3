"""Kelvin-Helmholtz diagnostics: mode amplitude, growth rate, pressure jump, mixing.

    python -m sph.khmode SNAPSHOT [SNAPSHOT ...] [--label NAME] [--table OUT.txt]
                         [--plot OUT.png]
    python -m sph.khmode --runs kh kh2 kh3 [--table OUT.txt] [--plot OUT.png]
                         [--density OUT.png] [--pressure OUT.png] [--times T ...]
                         [--reference kh_reference.txt]

``--runs BASE ...`` reads every ``<BASE>_<k>.txt`` in the current folder.  For each run
it prints the growth rate of the seeded mode against linear theory and the pressure
spread at the interfaces; ``--table`` writes t, M and the spreads of every run,
``--plot`` draws ln M against t with the linear-theory slope, ``--density`` and
``--pressure`` draw maps of every run at ``--times`` (default 0.5 1 2 and 1).
``--reference`` (a grid code's M(t), benchmarks/kh_reference.py) prints each run's
error against it (reference_error) and makes ``--plot`` draw M(t) beside it.

Mode amplitude (McNally, Lyra & Passy 2012, ApJS 201, 18, section 3): with the weight
E(y) = exp(-4 pi |y - 1/4|) for y < 1/2 and exp(-4 pi |(1 - y) - 1/4|) for y >= 1/2,
    s = sum vy_i V_i sin(4 pi x_i) E(y_i),   c = same with cos,   d = sum V_i E(y_i),
    M = 2 sqrt((s/d)^2 + (c/d)^2),
V_i = m_i / rho_i the SPH volume.  A field vy = A sin(4 pi x + phi), uniform in y,
gives M = A.  Imports no compiled code.
"""
import argparse
import glob
import os
import re
import sys

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

from sph.plot import draw_map  # noqa: E402
from sph.snapshot import SnapshotError, read_header, read_snapshot, write_table  # noqa: E402

# The KH scene (DESIGN.md "Scenes"; the same numbers as sph.ics, which is not imported
# here so that the diagnostics never depend on the code that made the run).
DENSE_RHO, LIGHT_RHO = 2.0, 1.0
SHEAR = 1.0                  # vx jumps from -0.5 to +0.5
WAVELENGTH = 0.5             # of the seeded mode: k = 4 pi
BACKGROUND_PRESSURE = 2.5
INTERFACES = (0.25, 0.75)

# Growth-rate window (see growth_window)
START_RISE = 1.10            # first output with M >= 1.1 x its minimum
STOP_FRACTION = 0.25         # last output with M <= 1/4 of the saturated amplitude
MIN_POINTS = 3

# Mixing measure: density within the middle third of the jump 1 .. 2
MIXED_RHO = (LIGHT_RHO + (DENSE_RHO - LIGHT_RHO) / 3.0,
             LIGHT_RHO + 2.0 * (DENSE_RHO - LIGHT_RHO) / 3.0)


class KHError(ValueError):
    """Inputs the KH diagnostics cannot work with."""


# --------------------------------------------------------------------------- mode

def mode_weight(y):
    """McNally's weight E(y): exp(-4 pi d), d the distance to the nearer interface
    y = 1/4 (y < 1/2) or y = 3/4 (y >= 1/2, written as |(1 - y) - 1/4|)."""
    y = np.mod(np.asarray(y, dtype=float), 1.0)
    k = 2.0 * np.pi / WAVELENGTH
    return np.where(y < 0.5, np.exp(-k * np.abs(y - 0.25)),
                    np.exp(-k * np.abs((1.0 - y) - 0.25)))


def volumes(cols):
    """SPH volumes m_i / rho_i; the KH particles have equal masses, so without a mass
    column V_i = 1 / rho_i (the constant factor cancels in s/d and c/d)."""
    rho = np.asarray(cols["rho"], dtype=float)
    mass = cols.get("m", cols.get("mass"))
    return (1.0 if mass is None else np.asarray(mass, dtype=float)) / rho


def mode_projection(cols):
    """(s, c, d) of McNally et al. 2012 for one snapshot's columns."""
    for name in ("x", "y", "vy", "rho"):
        if name not in cols:
            raise KHError(f"snapshot has no column {name}: not a 2-D KH snapshot")
    k = 2.0 * np.pi / WAVELENGTH
    x = np.asarray(cols["x"], dtype=float)
    weight = volumes(cols) * mode_weight(cols["y"])
    wv = weight * np.asarray(cols["vy"], dtype=float)
    return np.sum(wv * np.sin(k * x)), np.sum(wv * np.cos(k * x)), np.sum(weight)


def mode_amplitude(cols):
    """M = 2 sqrt((s/d)^2 + (c/d)^2) of one snapshot (dict column -> array)."""
    s, c, d = mode_projection(cols)
    return float(2.0 * np.hypot(s / d, c / d))


def snapshot_time(path, header):
    """The time in a snapshot's header."""
    try:
        return float(header["time"])
    except (KeyError, ValueError):
        raise KHError(f"{path}: no '# time' header line") from None


def load(path):
    """(time, header, columns) of a snapshot."""
    header, cols = read_snapshot(path)
    return snapshot_time(path, header), header, cols


def amplitude_series(paths):
    """(t, M) arrays over the snapshots, sorted by time."""
    rows = []
    for path in paths:
        t, _, cols = load(path)
        rows.append((t, mode_amplitude(cols)))
    rows.sort()
    t, m = (np.array(v) for v in zip(*rows)) if rows else (np.array([]), np.array([]))
    return t, m


# --------------------------------------------------------------------------- growth

def linear_rate(rho1=DENSE_RHO, rho2=LIGHT_RHO, dv=SHEAR, wavelength=WAVELENGTH):
    """Incompressible vortex-sheet growth rate k dv sqrt(rho1 rho2) / (rho1 + rho2)."""
    k = 2.0 * np.pi / wavelength
    return k * dv * np.sqrt(rho1 * rho2) / (rho1 + rho2)


def growth_window(t, M, start_rise=START_RISE, stop_fraction=STOP_FRACTION,
                  min_points=MIN_POINTS):
    """Indices (i0, i1), inclusive, of the linear phase of M(t), and the number of
    outputs the rule itself found (before widening).

    The seed is not the eigenmode: it projects on the growing and the decaying mode
    (and sound), so M first falls; its minimum before the peak marks where the growing
    mode takes over.  The window starts at the first output after that minimum where
    M >= 1.1 M_min (the decaying part no longer matters), and ends at the last output
    with M <= max(M) / 4: for a saturating growth dlnM/dt ~ sigma (1 - M/M_sat), the
    slope there is still >= 3/4 of the linear one.  If that leaves fewer than
    `min_points` outputs, the window is widened towards later outputs (flagged by the
    caller: the third value returned is the number of outputs before widening)."""
    t, M = np.asarray(t, dtype=float), np.asarray(M, dtype=float)
    if len(t) < min_points:
        raise KHError(f"{len(t)} outputs: too few for a growth rate")
    peak = int(np.argmax(M))
    low = int(np.argmin(M[:peak + 1]))
    rising = np.nonzero(M[low:peak + 1] >= start_rise * M[low])[0]
    if len(rising) == 0:
        raise KHError("M does not grow: no linear phase to fit")
    i0 = low + int(rising[0])
    below = np.nonzero(M[i0:peak + 1] <= stop_fraction * M[peak])[0]
    i1 = i0 + int(below[-1]) if len(below) else i0
    natural = i1 - i0 + 1
    while i1 - i0 + 1 < min_points and i1 < len(t) - 1:
        i1 += 1
    while i1 - i0 + 1 < min_points and i0 > 0:
        i0 -= 1
    return i0, i1, natural


def growth_rate(t, M, window=None):
    """Least-squares slope of ln M against t: (rate, (t0, t1), npoints).

    `window` is (t0, t1) in time, or None for the automatic window of
    `growth_window`."""
    t, M = np.asarray(t, dtype=float), np.asarray(M, dtype=float)
    if window is None:
        i0, i1, _ = growth_window(t, M)
        pick = slice(i0, i1 + 1)
    else:
        pick = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
        if np.count_nonzero(pick) < 2:
            raise KHError(f"fewer than 2 outputs in the window {window}")
    tw, lw = t[pick], np.log(M[pick])
    rate, _ = np.polyfit(tw, lw, 1)
    return float(rate), (float(tw[0]), float(tw[-1])), len(tw)


# --------------------------------------------------------------------------- reference

ERROR_WINDOW = (0.1, 1.5)   # of reference_error: linear growth and the start of the
                            # non-linear phase, before the billows of every code differ
REFERENCE_KEYS = ("code", "solver", "limiter", "state", "resolutions", "mode", "command")


def read_reference(path):
    """A grid-code reference table (benchmarks/kh_reference.py): dict with the header
    lines (code, solver, limiter, state, ...), t, and M: {resolution: array}, in the
    order of the columns (coarse to fine)."""
    header, cols = read_snapshot(path)
    missing = [key for key in REFERENCE_KEYS if key not in header]
    if missing or "t" not in cols:
        raise KHError(f"{path}: not a KH reference table (no {', '.join(missing) or 't'} "
                      "in its header); make it with benchmarks/kh_reference.py")
    amps = {int(name[2:]): col for name, col in cols.items() if name.startswith("M_")}
    if not amps:
        raise KHError(f"{path}: no M_<resolution> column")
    return dict(header={key: header[key] for key in header if key != "params"},
                t=cols["t"], M=amps)


def reference_curve(ref, resolution=None):
    """(t, M) of one resolution of a reference (default: the finest)."""
    res = max(ref["M"]) if resolution is None else resolution
    return ref["t"], ref["M"][res]


def reference_error(t, M, t_ref, M_ref, window=ERROR_WINDOW):
    """One number for a run against the reference: the mean of |ln M - ln M_ref| over
    the run's outputs with window[0] <= t <= window[1], M_ref taken between its own
    times by linear interpolation of ln M_ref.  0.1 is a 10% error throughout; the
    log weighs the small early amplitudes as much as the large late ones."""
    t, M = np.asarray(t, dtype=float), np.asarray(M, dtype=float)
    pick = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if np.count_nonzero(pick) < 2:
        raise KHError(f"fewer than 2 outputs in {window[0]:g} <= t <= {window[1]:g}")
    if t[pick].min() < t_ref.min() - 1e-9 or t[pick].max() > t_ref.max() + 1e-9:
        raise KHError(f"the reference covers t = {t_ref.min():g} .. {t_ref.max():g} only")
    ln_ref = np.interp(t[pick], t_ref, np.log(M_ref))
    return float(np.mean(np.abs(np.log(M[pick]) - ln_ref)))


# --------------------------------------------------------------------------- pressure

def default_band(cols):
    """One particle spacing of the light medium, sqrt(m / rho_light): with
    N ~ 3/4 Ngrid^2 particles and m = 2 / Ngrid^2 that is sqrt(1.5 / N).  A band of
    this half-width holds, at t = 0, the light row and the two dense rows nearest to
    each interface -- the particles whose SPH density is smoothed over the jump and
    which therefore carry the spurious pressure blip of standard SPH."""
    return float(np.sqrt(1.5 / len(cols["x"])))


def interface_mask(y, band):
    """Particles within `band` of y = 1/4 or 3/4 (periodic in y)."""
    y = np.mod(np.asarray(y, dtype=float), 1.0)
    return np.any([np.abs(y - y0) < band for y0 in INTERFACES], axis=0)


def pressure_spread(cols, band=None, mask=None, p0=BACKGROUND_PRESSURE):
    """Spread of P at the interfaces, relative to the background pressure p0 = 2.5.

    The particles are those within `band` (default `default_band`) of y = 1/4 and 3/4,
    or those of `mask` (e.g. the particles that started there: a Lagrangian band).
    Returns dict: range = (max - min) / p0, std = std / p0, mean = mean / p0 - 1, n."""
    if mask is None:
        band = default_band(cols) if band is None else band
        mask = interface_mask(cols["y"], band)
    pres = np.asarray(cols["P"], dtype=float)[mask]
    if pres.size == 0:
        raise KHError(f"no particle within {band} of the interfaces")
    return dict(range=float((pres.max() - pres.min()) / p0),
                std=float(pres.std() / p0), mean=float(pres.mean() / p0 - 1.0),
                n=int(pres.size))


def mixed_fraction(cols, rho_range=MIXED_RHO):
    """Fraction of the area (sum of V_i) where rho lies in the middle third of the
    jump, 4/3 < rho < 5/3: neither phase.  Standard SPH keeps each particle's entropy,
    so its two phases stay apart (only the one-h-thick smoothed layer is in between);
    conduction lets the entropies, hence the densities, mix."""
    rho = np.asarray(cols["rho"], dtype=float)
    vol = volumes(cols) * np.ones_like(rho)
    mid = (rho > rho_range[0]) & (rho < rho_range[1])
    return float(vol[mid].sum() / vol.sum())


# --------------------------------------------------------------------------- runs

def run_snapshots(base, folder="."):
    """Paths of <base>_<k>.txt in `folder`, sorted by k."""
    pattern = re.compile(re.escape(base) + r"_(\d+)\.txt$")
    found = []
    for path in glob.glob(os.path.join(folder, glob.escape(base) + "_*.txt")):
        match = pattern.search(os.path.basename(path))
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        raise KHError(f"no {base}_<k>.txt in {os.path.abspath(folder)}")
    return [path for _, path in sorted(found)]


def analyse(paths, band=None):
    """Per-snapshot diagnostics of one run: dict of arrays t, M, P_std, P_range,
    Pl_std, Pl_range (the Lagrangian band: particles within `band` of an interface
    in the first snapshot -- snapshot rows are the particles in ID order, as sph.run
    writes them), mixed."""
    rows, first = [], None
    for path in paths:
        t, _, cols = load(path)
        if first is None:
            width = default_band(cols) if band is None else band
            first = interface_mask(cols["y"], width)
        if len(cols["y"]) != len(first):
            raise KHError(f"{path}: particle number differs from {paths[0]}")
        eul = pressure_spread(cols, band=width)
        lag = pressure_spread(cols, mask=first)
        rows.append((t, mode_amplitude(cols), eul["std"], eul["range"], lag["std"],
                     lag["range"], mixed_fraction(cols)))
    rows.sort()
    names = ("t", "M", "P_std", "P_range", "Pl_std", "Pl_range", "mixed")
    return {name: np.array(col) for name, col in zip(names, zip(*rows))}


def growth_report(label, result, window=None):
    """One line: growth rate of the run against linear theory; and the fit
    (rate, (t0, t1), n) of growth_rate, or None."""
    sigma = linear_rate()
    try:
        fit = rate, (t0, t1), n = growth_rate(result["t"], result["M"], window)
        natural = n if window else growth_window(result["t"], result["M"])[2]
    except KHError as err:
        return f"{label}: no growth rate ({err})", None
    note = "" if natural >= MIN_POINTS else (
        f"  [only {natural} output(s) between the 10% rise and M_max/4: window "
        "widened, no clean exponential phase resolved]")
    return (f"{label}: growth rate {rate:6.3f} over t = {t0:.3g} .. {t1:.3g} ({n} outputs)"
            f" = {rate / sigma:5.2f} x linear theory {sigma:.3f};  M max {result['M'].max():.4f}"
            f" at t = {result['t'][np.argmax(result['M'])]:.3g}{note}"), fit


def write_runs_table(path, labels, results):
    """t, then per run M, P_std, P_range, Pl_std, Pl_range, mixed (NaN where a run has
    no output at that time)."""
    times = np.unique(np.round(np.concatenate([r["t"] for r in results]), 9))
    keys = ("M", "P_std", "P_range", "Pl_std", "Pl_range", "mixed")
    columns = [times]
    names = ["t"]
    for label, res in zip(labels, results):
        index = {round(t, 9): k for k, t in enumerate(res["t"])}
        for key in keys:
            columns.append(np.array([res[key][index[t]] if t in index else np.nan
                                     for t in times]))
            names.append(f"{key}_{label}")
    header = ("sph.khmode: KH mode amplitude M (McNally et al. 2012) and the pressure "
              "spread at the interfaces, relative to P = 2.5\n"
              "P_*: band |y - y_interface| < one light-medium spacing; Pl_*: the "
              "particles that started in that band; mixed: area fraction with "
              "4/3 < rho < 5/3\ncolumns " + " ".join(names))
    write_table(path, np.column_stack(columns), header)
    return path


def draw_reference(ax, ref):
    """The reference's M(t), every resolution, in greys (finest darkest), on `ax`."""
    res = sorted(ref["M"])
    for k, n in enumerate(res):
        grey = str(0.6 * (len(res) - 1 - k) / max(1, len(res) - 1))
        ax.plot(ref["t"], ref["M"][n], "-", lw=2.5, color=grey,
                label=f"{ref['header']['code'].split(',')[0]} {n}$^2$")


def plot_against_reference(labels, results, ref, out, errors=None, title=None):
    """M(t) of each run with the grid-code reference, log scale; the legend gives each
    run's reference_error."""
    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    draw_reference(ax, ref)
    for k, (label, res) in enumerate(zip(labels, results)):
        err = (errors or {}).get(label)
        text = label if err is None else f"{label} (error {err:.3f})"
        ax.plot(res["t"], res["M"], "o-", ms=3, color=f"C{k % 10}", label=text)
    ax.axvspan(*ERROR_WINDOW, color="0.9", zorder=0)
    ax.set(yscale="log", xlabel="t", ylabel="M",
           title=title or "KH mode amplitude against the grid code")
    ax.legend(fontsize="x-small")
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def draw_growth(ax, labels, results, fits=None):
    """ln M against t for each run on `ax`, with the fitted line (thick, pale) and the
    linear-theory slope (dashed) drawn from the start of each run's fit window."""
    sigma = linear_rate()
    for k, (label, res) in enumerate(zip(labels, results)):
        color = f"C{k % 10}"
        ax.plot(res["t"], np.log(res["M"]), "o-", ms=3, color=color, label=label)
        fit = (fits or {}).get(label)
        if fit:
            rate, (t0, t1), _ = fit
            pick = (res["t"] >= t0 - 1e-9) & (res["t"] <= t1 + 1e-9)
            lm = np.log(res["M"][pick])
            tt = np.array([t0, t1])
            b = np.mean(lm - rate * res["t"][pick])
            ax.plot(tt, b + rate * tt, "-", lw=4, alpha=0.35, color=color)
            tl = np.array([t0, t0 + 2.0 / sigma])
            ax.plot(tl, lm[0] + sigma * (tl - t0), "--", lw=1, color=color)
    ax.plot([], [], "k--", lw=1, label=f"linear theory, slope {sigma:.2f}")
    ax.plot([], [], "k-", lw=4, alpha=0.35, label="fit (growth window)")
    ax.set(xlabel="t", ylabel="ln M")
    ax.legend(fontsize="small")
    return ax


def plot_growth(labels, results, out, fits=None, title=None):
    """ln M against t for each run (see draw_growth), saved to `out`."""
    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    draw_growth(ax, labels, results, fits)
    ax.set_title(title or "KH mode amplitude (McNally et al. 2012)")
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out


def plot_maps(grid, out, name="rho", vmin=None, vmax=None, cmap="viridis",
              panel=2.3, dpi=80, npix=200):
    """grid: list of rows, each a list of (title, cols); one colour scale.  cols is a
    snapshot's columns, or a 2-D array of a grid code's cells, field[y, x]."""
    nrows, ncols = len(grid), max(len(row) for row in grid)
    fig, axes = plt.subplots(nrows, ncols, squeeze=False, layout="constrained",
                             figsize=(panel * ncols + 0.9, panel * nrows + 0.3))
    im = None
    for r, row in enumerate(grid):
        for c in range(ncols):
            ax = axes[r][c]
            if c >= len(row):
                ax.set_visible(False)
                continue
            title, cols = row[c]
            if isinstance(cols, np.ndarray):
                im = ax.imshow(cols, origin="lower", extent=(0, 1, 0, 1), vmin=vmin,
                               vmax=vmax, cmap=cmap, interpolation="nearest")
            else:
                im = draw_map(ax, cols, name, vmin, vmax, cmap, npix=npix)
            ax.set(xticks=[], yticks=[])
            ax.set_title(title, fontsize="small")
    fig.colorbar(im, ax=axes.ravel().tolist(), label=name, shrink=0.9)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _at_time(paths, time):
    """Columns of the snapshot at `time`, found by the headers, read once."""
    for path in paths:
        if abs(snapshot_time(path, read_header(path)) - time) < 1e-9:
            return load(path)[2]
    raise KHError(f"no snapshot at t = {time} among {os.path.dirname(paths[0]) or '.'}"
                  f"/{os.path.basename(paths[0]).rsplit('_', 1)[0]}_<k>.txt")


def _parser():
    p = argparse.ArgumentParser(prog="sph khmode", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshots", nargs="*", metavar="SNAPSHOT")
    p.add_argument("--runs", nargs="+", metavar="BASE",
                   help="read <BASE>_<k>.txt in the current folder, one run per BASE")
    p.add_argument("--label", help="name of the SNAPSHOT run (default: its base name)")
    p.add_argument("--table", metavar="OUT.txt", help="write t, M, pressure spreads")
    p.add_argument("--plot", metavar="OUT.png", help="ln M against t")
    p.add_argument("--density", metavar="OUT.png", help="density maps (runs x times)")
    p.add_argument("--pressure", metavar="OUT.png", help="pressure maps (runs x times)")
    p.add_argument("--times", nargs="+", type=float, metavar="T",
                   help="times of the maps (default 0.5 1 2 for --density, 1 for "
                        "--pressure)")
    p.add_argument("--band", type=float, help="half-width of the interface band "
                   "(default one light-medium particle spacing)")
    p.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"),
                   help="fit window of the growth rate (default automatic)")
    p.add_argument("--reference", metavar="REF.txt",
                   help="grid-code M(t) (kh_reference.txt): print each run's error "
                        "against its finest resolution; --plot then draws M(t) with it")
    p.add_argument("--reference-density", metavar="REF.npz",
                   help="a grid code's density maps (kh_reference.py --fields): a row "
                        "beside the runs' --density maps, at the same --times")
    return p


def reference_maps(path, times):
    """(title, rho[y, x]) of a grid code's saved density at each time."""
    try:
        with np.load(path) as saved:
            fields = {key: saved[key] for key in saved.files}
    except (OSError, ValueError) as err:
        raise KHError(f"{path}: cannot read the reference density ({err})") from None
    row = []
    for t in times:
        key = f"rho_t{t:g}"
        if key not in fields:
            raise KHError(f"{path} has no density at t = {t:g} (it has "
                          f"{', '.join(sorted(fields))})")
        row.append((f"grid code, t = {t:g}", fields[key]))
    return row


def _main(args):
    if args.runs and args.snapshots:
        raise KHError("give SNAPSHOT files or --runs, not both")
    if args.runs:
        labels = list(args.runs)
        paths = [run_snapshots(base) for base in labels]
    elif args.snapshots:
        base = os.path.basename(args.snapshots[0]).rsplit("_", 1)[0]
        labels, paths = [args.label or base], [list(args.snapshots)]
    else:
        raise KHError("nothing to do: give SNAPSHOT files or --runs BASE ...")
    results = [analyse(p, args.band) for p in paths]
    window = tuple(args.window) if args.window else None
    fits = {}
    print(f"linear theory: sigma = k dv sqrt(rho1 rho2)/(rho1 + rho2) = {linear_rate():.4f}")
    for label, res in zip(labels, results):
        line, fit = growth_report(label, res, window)
        print(line)
        if fit is not None:
            fits[label] = fit
    print(f"{'run':>8s} {'t':>6s} {'M':>9s} {'P_std':>8s} {'P_range':>8s} "
          f"{'Pl_std':>8s} {'Pl_range':>8s} {'mixed':>7s}")
    for label, res in zip(labels, results):
        for k in range(len(res["t"])):
            print(f"{label:>8s} {res['t'][k]:6.3g} {res['M'][k]:9.5f} {res['P_std'][k]:8.4f} "
                  f"{res['P_range'][k]:8.4f} {res['Pl_std'][k]:8.4f} "
                  f"{res['Pl_range'][k]:8.4f} {res['mixed'][k]:7.4f}")
    errors = {}
    if args.reference:
        ref = read_reference(args.reference)
        t_ref, m_ref = reference_curve(ref)
        print(f"reference {args.reference}: {ref['header']['code'].split(',')[0]}, "
              f"{max(ref['M'])}^2; error = mean |ln M - ln M_ref| over "
              f"{ERROR_WINDOW[0]:g} <= t <= {ERROR_WINDOW[1]:g}")
        for label, res in zip(labels, results):
            errors[label] = reference_error(res["t"], res["M"], t_ref, m_ref)
            print(f"{label}: error {errors[label]:.3f} against the reference")
    if args.table:
        print(f"wrote {write_runs_table(args.table, labels, results)}")
    if args.plot and args.reference:
        print(f"wrote {plot_against_reference(labels, results, ref, args.plot, errors)}")
    elif args.plot:
        print(f"wrote {plot_growth(labels, results, args.plot, fits)}")
    for kind, out in (("rho", args.density), ("P", args.pressure)):
        if not out:
            continue
        times = args.times or ([0.5, 1.0, 2.0] if kind == "rho" else [1.0])
        grid = [[(f"{label}, t = {t:g}", _at_time(p, t)) for t in times]
                for label, p in zip(labels, paths)]
        if kind == "rho" and args.reference_density:
            grid.append(reference_maps(args.reference_density, times))
        if len(times) == 1:  # one time: the runs side by side
            grid = [[row[0] for row in grid]]
        if kind == "rho":
            lo, hi = 0.9 * LIGHT_RHO, 1.05 * DENSE_RHO
            print(f"wrote {plot_maps(grid, out, 'rho', lo, hi)}")
        else:
            allp = np.concatenate([c["P"] for row in grid for _, c in row])
            half = max(np.percentile(np.abs(allp - BACKGROUND_PRESSURE), 99.5), 1e-3)
            lo, hi = BACKGROUND_PRESSURE - half, BACKGROUND_PRESSURE + half
            print(f"wrote {plot_maps(grid, out, 'P', lo, hi, 'coolwarm')}")
    return 0


def main(argv=None):
    """Command line entry point; returns the exit status (0 ok, 2 error)."""
    args = _parser().parse_args(argv)
    try:
        return _main(args)
    except (KHError, SnapshotError) as err:
        print(f"khmode: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        sys.stderr.close()
        return 0
    except OSError as err:
        print(f"khmode: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
