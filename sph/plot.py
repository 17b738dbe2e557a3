"""Plots of SPH snapshots, with the exact solution where there is one.

    python -m sph.plot SNAPSHOT [SNAPSHOT ...] [--reference REF] [--out PNG]
                       [--xlim A B] [--all] [--labels NAME ...] [--strip] [--nbins N]

1-D: rho, v, P, u (and alpha, when present) against x; one marker and colour per
snapshot, the reference as a black line (u_ref = P / ((Gamma - 1) rho), Gamma from
the snapshot's ``# param Gamma``).
2-D: density and pressure maps of one snapshot; ``--strip``: a row of density maps of
several snapshots on one colour scale (e.g. kh, kh2, kh3).
3-D: rho, P, vr against r: particles as grey points (at most 20000 drawn), means in
radial bins as coloured markers (one colour per snapshot), the reference in black.

The default output is the first SNAPSHOT with .txt replaced by .png. ``--xlim``
limits x (1-D, 2-D) or r (3-D); in 1-D with a reference the default is the
reference's range, ``--all`` shows every particle. Imports no compiled code.
"""
import argparse
import os
import sys

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

from sph.compare import binned_means, dimension, load  # noqa: E402
from sph.snapshot import SnapshotError  # noqa: E402

MARKERS = "os^Dv<>ph*"
MAX_POINTS = 20000  # particles drawn in radial plots
RADIAL_COLUMNS = ("rho", "P", "vr")
NEEDED = {1: ("x",), 2: ("x", "y", "rho", "P"), 3: ("r",) + RADIAL_COLUMNS}


class PlotError(ValueError):
    """Inputs that cannot be plotted together."""


def default_output(snapshot):
    """SNAPSHOT with .txt replaced by .png (.png appended otherwise)."""
    root, ext = os.path.splitext(snapshot)
    return (root if ext == ".txt" else snapshot) + ".png"


def _title(headers, what):
    times = sorted({h.get("time", "?") for h in headers})
    return f"{what}, t = {', '.join(times)}"


def _save(fig, out):
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _gamma(header):
    try:
        return float(header["params"]["Gamma"])
    except (KeyError, ValueError):
        return None


def _with_u(reference, gamma):
    """1-D reference columns plus u = P / ((gamma - 1) rho) when gamma is known."""
    ref = dict(reference)
    if gamma is not None and gamma != 1 and {"P", "rho"} <= set(ref):
        ref["u"] = ref["P"] / ((gamma - 1.0) * ref["rho"])
    return ref


def _style(k):
    return {"marker": MARKERS[k % len(MARKERS)], "color": f"C{k % 10}", "ls": "none"}


def _panels(n, per_row, size=(5.0, 4.0)):
    nrows = -(-n // per_row)
    fig, axes = plt.subplots(nrows, per_row, squeeze=False, layout="constrained",
                             figsize=(size[0] * per_row, size[1] * nrows))
    axes = axes.ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def plot_1d(snaps, labels, out, reference=None, xlim=None, every_particle=False):
    """snaps: list of (header, columns); reference: columns x v rho P, or None.

    x spans xlim, else the reference's range (the free ends' particles that fly out
    beyond the box would squeeze the part to compare), else, or with every_particle,
    all particles.  Only the particles inside the x range are drawn, so that the
    y axes scale to them."""
    names = ["rho", "v", "P", "u"]
    if any("alpha" in cols for _, cols in snaps):
        names.append("alpha")
    fig, axes = _panels(len(names), 2 if len(names) == 4 else 3)
    ref = None if reference is None else _with_u(reference, _gamma(snaps[0][0]))
    if xlim is None and ref is not None and not every_particle:
        xlim = (float(np.min(ref["x"])), float(np.max(ref["x"])))
    for ax, name in zip(axes, names):
        for k, ((_, cols), label) in enumerate(zip(snaps, labels)):
            if name in cols:
                x = cols["x"]
                shown = slice(None) if xlim is None else (x >= xlim[0]) & (x <= xlim[1])
                ax.plot(x[shown], cols[name][shown], ms=2, label=label, **_style(k))
        if ref is not None and name in ref:
            ax.plot(ref["x"], ref[name], "k-", lw=1, label="exact")
        ax.set(xlabel="x", ylabel=name, xlim=xlim)
    axes[0].legend(fontsize="small", markerscale=2)
    fig.suptitle(_title([h for h, _ in snaps], "1-D shock tube"))
    return _save(fig, out)


def render_map(cols, name, npix=200):
    """A (npix, npix) image of column `name` of a snapshot in the periodic unit box
    (the 2-D scene): every particle painted as a square of its own SPH volume
    V_i = m / rho_i, with equal masses V_i = (1 / rho_i) / sum_j (1 / rho_j), so that
    the squares tile the box; overlaps are averaged.  Rows are y, from y = 0 up."""
    x = np.mod(np.asarray(cols["x"], dtype=float), 1.0)
    y = np.mod(np.asarray(cols["y"], dtype=float), 1.0)
    value = np.asarray(cols[name], dtype=float)
    inv_rho = 1.0 / np.asarray(cols["rho"], dtype=float)
    half = 0.5 * np.sqrt(inv_rho / inv_rho.sum())
    reach = int(np.ceil(half.max() * npix)) + 1
    total = np.zeros((npix, npix))
    weight = np.zeros((npix, npix))
    ix0, iy0 = np.floor(x * npix).astype(int), np.floor(y * npix).astype(int)
    for di in range(-reach, reach + 1):
        ix = ix0 + di
        inside_x = np.abs((ix + 0.5) / npix - x) <= half
        for dj in range(-reach, reach + 1):
            iy = iy0 + dj
            pick = inside_x & (np.abs((iy + 0.5) / npix - y) <= half)
            np.add.at(total, (iy[pick] % npix, ix[pick] % npix), value[pick])
            np.add.at(weight, (iy[pick] % npix, ix[pick] % npix), 1.0)
    image = np.where(weight > 0, total / np.maximum(weight, 1.0), np.nan)
    for _ in range(3):  # the rare pixel between squares: mean of its painted neighbours
        hole = np.isnan(image)
        if not hole.any():
            break
        near = np.array([np.roll(image, shift, axis) for shift in (1, -1) for axis in (0, 1)])
        count = np.sum(~np.isnan(near), axis=0)
        mean = np.nansum(near, axis=0) / np.maximum(count, 1)
        image[hole & (count > 0)] = mean[hole & (count > 0)]
    return image


def draw_map(ax, cols, name, vmin=None, vmax=None, cmap="viridis", xlim=None, npix=200):
    """render_map of `name` on ax; returns the image, for a colour bar."""
    im = ax.imshow(render_map(cols, name, npix), origin="lower", extent=(0, 1, 0, 1),
                   vmin=vmin, vmax=vmax, cmap=cmap, interpolation="nearest")
    ax.set(xlim=xlim or (0.0, 1.0), ylim=(0.0, 1.0))
    return im


def plot_2d_maps(header, cols, out, xlim=None):
    """Density and pressure maps of one 2-D snapshot side by side."""
    fig, axes = _panels(2, 2, size=(5.5, 4.8))
    for ax, name in zip(axes, ("rho", "P")):
        fig.colorbar(draw_map(ax, cols, name, xlim=xlim), ax=ax, label=name)
        ax.set(title=name, xlabel="x", ylabel="y")
    fig.suptitle(_title([header], "2-D"))
    return _save(fig, out)


def plot_2d_strip(snaps, labels, out, xlim=None):
    """A row of density maps of several 2-D snapshots on one colour scale."""
    rho = np.concatenate([cols["rho"] for _, cols in snaps])
    fig, axes = _panels(len(snaps), len(snaps), size=(4.5, 4.5))
    for ax, (header, cols), label in zip(axes, snaps, labels):
        sc = draw_map(ax, cols, "rho", rho.min(), rho.max(), xlim=xlim)
        ax.set(title=f"{label}, t = {header.get('time', '?')}", xlabel="x", ylabel="y")
    fig.colorbar(sc, ax=list(axes), label="rho", shrink=0.9)
    return _save(fig, out)


def _inscribed_radius(cols):
    """Radius of the largest centred sphere inside the particle box."""
    if {"x", "y", "z"} <= set(cols):
        return float(min(np.max(np.abs(cols[c])) for c in "xyz"))
    return float(np.max(cols["r"]))


def _subsample(n, limit, seed=0):
    if n <= limit:
        return slice(None)
    return np.sort(np.random.default_rng(seed).choice(n, limit, replace=False))


def plot_radial(snaps, labels, out, reference=None, xlim=None, nbins=50):
    """rho, P, vr against r for 3-D snapshots: particles, binned means, reference."""
    r_max = xlim[1] if xlim else min(_inscribed_radius(c) for _, c in snaps)
    edges = np.linspace(0.0, r_max, nbins + 1)
    fig, axes = _panels(3, 3, size=(5.0, 4.2))
    for k, ((_, cols), label) in enumerate(zip(snaps, labels)):
        pick = _subsample(len(cols["r"]), MAX_POINTS // len(snaps), seed=k)
        centres, means, _ = binned_means(cols["r"], {n: cols[n] for n in RADIAL_COLUMNS},
                                         edges)
        for ax, name in zip(axes, RADIAL_COLUMNS):
            ax.plot(cols["r"][pick], cols[name][pick], ".", ms=1, color="0.7",
                    rasterized=True, label="particles" if k == 0 else None)
            ax.plot(centres, means[name], ms=4, label=f"{label} (binned)", **_style(k))
    for ax, name in zip(axes, RADIAL_COLUMNS):
        if reference is not None and name in reference:
            ax.plot(reference["r"], reference[name], "k-", lw=1.2, label="exact")
        ax.set(xlabel="r", ylabel=name, xlim=xlim or (0.0, r_max))
    axes[0].legend(fontsize="small", markerscale=2)
    fig.suptitle(_title([h for h, _ in snaps], "3-D Sedov blast"))
    return _save(fig, out)


def _parser():
    p = argparse.ArgumentParser(prog="python -m sph.plot", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshots", nargs="+", metavar="SNAPSHOT")
    p.add_argument("--reference", metavar="REF", help="exact solution file (1-D, 3-D)")
    p.add_argument("--out", metavar="PNG", help="output image (default SNAPSHOT.png)")
    p.add_argument("--xlim", nargs=2, type=float, metavar=("A", "B"),
                   help="x (1-D, 2-D) or r (3-D) range; 1-D default: the reference's")
    p.add_argument("--all", action="store_true", dest="every_particle",
                   help="1-D: show every particle, not only the reference's range")
    p.add_argument("--labels", nargs="+", metavar="NAME", help="legend names")
    p.add_argument("--strip", action="store_true", help="2-D: row of density maps")
    p.add_argument("--nbins", type=int, default=50, help="3-D: radial bins (50)")
    return p


def _load_reference(path, coord):
    if path is None:
        return None
    _, ref = load(path)
    if coord not in ref:
        raise PlotError(f"{path}: reference has no column {coord}")
    return ref


def _plot(args):
    snaps = [load(path) for path in args.snapshots]
    labels = args.labels or [os.path.basename(path) for path in args.snapshots]
    if len(labels) != len(snaps):
        raise PlotError(f"{len(labels)} labels for {len(snaps)} snapshots")
    dims = {dimension(cols) for _, cols in snaps}
    if len(dims) > 1:
        raise PlotError("the snapshots have different dimensions")
    dim = dims.pop()
    for path, (_, cols) in zip(args.snapshots, snaps):
        missing = [c for c in NEEDED[dim] if c not in cols]
        if missing:
            raise PlotError(f"{path}: {dim}-D snapshot has no column(s) "
                            + " ".join(missing))
    out = args.out or default_output(args.snapshots[0])
    if dim == 1:
        ref = _load_reference(args.reference, "x")
        return plot_1d(snaps, labels, out, ref, args.xlim, args.every_particle)
    if dim == 3:
        if args.nbins < 1:
            raise PlotError("--nbins needs a positive number")
        ref = _load_reference(args.reference, "r")
        return plot_radial(snaps, labels, out, ref, args.xlim, args.nbins)
    if args.reference:
        print("plot: no 2-D reference; --reference ignored", file=sys.stderr)
    if args.strip:
        return plot_2d_strip(snaps, labels, out, args.xlim)
    if len(snaps) > 1:
        raise PlotError("several 2-D snapshots need --strip")
    return plot_2d_maps(*snaps[0], out, args.xlim)


def main(argv=None):
    """Command line entry point; returns the exit status (0 ok, 2 error)."""
    args = _parser().parse_args(argv)
    try:
        out = _plot(args)
    except (SnapshotError, PlotError) as err:
        print(f"plot: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"plot: cannot write {err.filename or args.out}: {err.strerror}",
              file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
