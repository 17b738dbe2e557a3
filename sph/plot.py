"""Plots of SPH snapshots, with the exact solution where there is one.

    sph plot SNAPSHOT [SNAPSHOT ...] [--reference REF] [--out PNG]
             [--xlim A B] [--all] [--labels NAME ...] [--strip] [--nbins N]
    sph plot kh_*.txt --movie kh.gif          (or kh.mp4, with ffmpeg)
    sph plot sedov_4.txt --slice [Z0] [--reference sedov_raw]

(`sph` is `python ../sph` in a scene folder, `python -m sph` elsewhere; `python -m
sph.plot` is the same command.)
1-D: rho, v, P, u (and alpha, when present) against x; one marker and colour per
snapshot, the reference as a black line (u_ref = P / ((Gamma - 1) rho), Gamma from
the snapshot's ``# param Gamma``).
2-D: density and pressure maps of one snapshot; ``--strip``: a row of density maps of
several snapshots on one colour scale (e.g. kh, kh2, kh3).
3-D: rho, P, vr against r: particles as grey points (at most 20000 drawn), means in
radial bins as coloured markers (one colour per snapshot), the reference in black.
``--slice [Z0]`` (3-D): a density map of the plane z = Z0 (default 0, through the
blast's centre), painted by the particles within one lattice spacing of it (see
slab), with the reference's shock radius as a circle when ``--reference`` is given.
``--movie OUT`` (2-D, or 3-D with ``--slice``): an animated GIF or MP4 of the density
maps of the snapshots in time order (files that are no snapshot, such as a glob's
kh_conservation.txt, are left out), on one colour scale, the time in each title.

The default output is the first SNAPSHOT with .txt replaced by .png. ``--xlim``
limits x (1-D, 2-D) or r (3-D); in 1-D with a reference the default is the
reference's range, ``--all`` shows every particle. Imports no compiled code.
"""
import argparse
import os
import sys
from collections import namedtuple

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

from sph.compare import (CompareError, binned_means, dimension, load,  # noqa: E402
                         reference_shock_radius)
from sph.movie import MovieError, write_movie  # noqa: E402
from sph.snapshot import SnapshotError, read_header  # noqa: E402

MARKERS = "os^Dv<>ph*"
MAX_POINTS = 20000  # particles drawn in radial plots
RADIAL_COLUMNS = ("rho", "P", "vr")
NEEDED = {1: ("x",), 2: ("x", "y", "rho", "P"), 3: ("r",) + RADIAL_COLUMNS}
SLICE_NEEDED = ("x", "y", "z", "rho")
# the scenes' boxes (DESIGN.md "Scenes"), as (lower corner, side): sph.ics is not
# imported, so that the plots never depend on the code that made the run
UNIT_BOX = (0.0, 1.0)     # the periodic 2-D box
SEDOV_BOX = (-0.5, 1.0)   # the 3-D cube [-0.5, 0.5]^3
NO_PARTICLE = "0.8"       # the colour of a slice's pixels that no particle paints

# one map of a movie or a slice: the particles to paint, their sides (None:
# tile_sides in 2-D), in which box, and what the title says besides the time
MapFrame = namedtuple("MapFrame", "time cols sides box what")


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


def tile_sides(rho, dim):
    """Each particle's side as a fraction of the box's: its SPH volume V_i = m / rho_i,
    with equal masses V_i = (1 / rho_i) / sum_j (1 / rho_j) of the box, to the power
    1 / dim, so that the squares (dim 2) or cubes (dim 3) fill the box."""
    inv_rho = 1.0 / np.asarray(rho, dtype=float)
    return (inv_rho / inv_rho.sum()) ** (1.0 / dim)


def render_map(cols, name, npix=200, box=UNIT_BOX, sides=None):
    """A (npix, npix) image of column `name` of a snapshot in the square box
    (lower corner, side), taken as periodic (the 2-D scene's box is; the Sedov blast
    never reaches the edges of its box): every particle painted as a square, its side
    `sides` (fractions of the box's side; default tile_sides in 2-D, so that the
    squares tile the box); overlaps are averaged.  Rows are y, from the bottom up."""
    lo, size = box
    x = np.mod(np.asarray(cols["x"], dtype=float) - lo, size) / size
    y = np.mod(np.asarray(cols["y"], dtype=float) - lo, size) / size
    value = np.asarray(cols[name], dtype=float)
    half = 0.5 * (tile_sides(cols["rho"], 2) if sides is None else np.asarray(sides))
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


def draw_map(ax, cols, name, vmin=None, vmax=None, cmap="viridis", xlim=None, npix=200,
             box=UNIT_BOX, sides=None):
    """render_map of `name` on ax; returns the image, for a colour bar."""
    lo, hi = box[0], box[0] + box[1]
    im = ax.imshow(render_map(cols, name, npix, box, sides), origin="lower",
                   extent=(lo, hi, lo, hi), vmin=vmin, vmax=vmax, cmap=cmap,
                   interpolation="nearest")
    ax.set(xlim=xlim or (lo, hi), ylim=(lo, hi))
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


def snapshot_time(header, path):
    try:
        return float(header["time"])
    except (KeyError, ValueError):
        raise PlotError(f"{path}: no '# time' header line") from None


def lattice_spacing(n, box=SEDOV_BOX):
    """The spacing of n particles on the 3-D scene's cubic lattice."""
    return box[1] / round(n ** (1.0 / 3.0))


def slab(cols, z0, box=SEDOV_BOX):
    """The particles of a 3-D snapshot that paint the plane z = z0, and their sides.

    A particle's side is the cube root of its SPH volume (tile_sides in 3-D, over all
    the particles, so that the cubes fill the box): it paints its own cube's face.
    The plane takes the particles within one lattice spacing of it (for z0 = 0 on the
    undisturbed lattice of an even Ngrid, the two planes of particles around it, which
    overlap instead of leaving gaps) or within their own side, which reaches farther for the few large
    particles of the rarefied centre of the blast (at Ngrid 32 and t = 0.04, eight
    particles, 2.6 spacings across, 1.5 spacings from the plane z = 0)."""
    sides = tile_sides(cols["rho"], 3)
    reach = np.maximum(lattice_spacing(len(sides), box), box[1] * sides)
    pick = np.abs(np.asarray(cols["z"], dtype=float) - z0) < reach
    if not pick.any():
        raise PlotError(f"no particle near the plane z = {z0:g}")
    return {name: np.asarray(c)[pick] for name, c in cols.items()}, sides[pick]


def map_frames(snaps, paths, dim, z0=None):
    """A MapFrame of each 2-D snapshot, or of each 3-D snapshot's slab around z0."""
    if dim == 2 and z0 is None:
        return [MapFrame(snapshot_time(h, p), c, None, UNIT_BOX, "")
                for (h, c), p in zip(snaps, paths)]
    if dim == 3 and z0 is not None:
        return [MapFrame(snapshot_time(h, p), *slab(c, z0), SEDOV_BOX, f"z = {z0:g}")
                for (h, c), p in zip(snaps, paths)]
    raise PlotError("--slice needs 3-D snapshots" if z0 is not None else
                    "--movie needs 2-D snapshots, or 3-D ones with --slice")


def _frame_title(frame, name):
    return ", ".join(filter(None, [name, frame.what, f"t = {frame.time:.4g}"]))


def plot_slice(frame, out, r_shock=None, xlim=None):
    """Density map of a 3-D snapshot's slab (MapFrame from map_frames), with the exact
    shock radius as a circle around the blast's centre when r_shock is given."""
    fig, ax = plt.subplots(figsize=(5.5, 4.8), layout="constrained")
    im = draw_map(ax, frame.cols, "rho", xlim=xlim, box=frame.box, sides=frame.sides)
    fig.colorbar(im, ax=ax, label="rho")
    if np.ma.getmaskarray(im.get_array()).any():  # unpainted pixels, not a density
        ax.set_facecolor(NO_PARTICLE)
        ax.add_patch(plt.Rectangle((0, 0), 0, 0, color=NO_PARTICLE,
                                   label="no particle near the plane"))
    if r_shock is not None:
        ax.add_patch(plt.Circle((0.0, 0.0), r_shock, fill=False, color="w", ls="--",
                                lw=1, label=f"exact shock, r = {r_shock:.3f}"))
    if ax.patches:
        ax.legend(loc="upper right", fontsize="small")
    ax.set(title=_frame_title(frame, "rho"), xlabel="x", ylabel="y")
    return _save(fig, out)


def plot_movie(frames, out, name="rho", xlim=None):
    """A movie of `name` maps of the frames in time order, on one colour scale."""
    frames = sorted(frames, key=lambda f: f.time)
    values = np.concatenate([f.cols[name] for f in frames])
    fig, ax = plt.subplots(figsize=(5.0, 4.4))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.1, top=0.93)  # fixed: no jitter
    first = frames[0]
    im = draw_map(ax, first.cols, name, values.min(), values.max(), xlim=xlim,
                  box=first.box, sides=first.sides)
    fig.colorbar(im, ax=ax, label=name)
    ax.set(title=_frame_title(first, name), xlabel="x", ylabel="y")

    def draw(frame):
        im.set_data(render_map(frame.cols, name, box=frame.box, sides=frame.sides))
        ax.set_title(_frame_title(frame, name))

    try:
        return write_movie(fig, frames, draw, out)
    finally:
        plt.close(fig)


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
    p = argparse.ArgumentParser(prog="sph plot", description=__doc__.split(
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
    p.add_argument("--slice", nargs="?", const=0.0, type=float, metavar="Z0",
                   help="3-D: density map of the plane z = Z0 (0, the blast's "
                        "centre, when not given) from the particles within one lattice "
                        "spacing of it; with --reference, the exact shock radius")
    p.add_argument("--movie", metavar="OUT.gif",
                   help="2-D, or 3-D with --slice: an animated GIF (or an .mp4, with "
                        "ffmpeg) of the density of the SNAPSHOTs in time order")
    return p


def _load_reference(path, coord):
    if path is None:
        return None
    _, ref = load(path)
    if coord not in ref:
        raise PlotError(f"{path}: reference has no column {coord}")
    return ref


def _only_snapshots(paths, snaps):
    """The snapshots among the files, without what a glob such as kh_*.txt also
    catches: the run's kh_conservation.txt."""
    kept = [(path, snap) for path, snap in zip(paths, snaps)
            if snap[0].get("sph") == "snapshot"]
    for path in sorted(set(paths) - {path for path, _ in kept}):
        print(f"plot: {path} is no snapshot; left out", file=sys.stderr)
    if not kept:
        raise PlotError("none of the files is a snapshot")
    return [path for path, _ in kept], [snap for _, snap in kept]


def _plot(args):
    paths = list(args.snapshots)
    snaps = [load(path) for path in paths]
    if args.movie:
        paths, snaps = _only_snapshots(paths, snaps)
    labels = args.labels or [os.path.basename(path) for path in paths]
    if len(labels) != len(snaps):
        raise PlotError(f"{len(labels)} labels for {len(snaps)} snapshots")
    dims = {dimension(cols) for _, cols in snaps}
    if len(dims) > 1:
        raise PlotError("the snapshots have different dimensions")
    dim = dims.pop()
    needed = SLICE_NEEDED if args.slice is not None and dim == 3 else NEEDED[dim]
    for path, (_, cols) in zip(paths, snaps):
        missing = [c for c in needed if c not in cols]
        if missing:
            raise PlotError(f"{path}: {dim}-D snapshot has no column(s) "
                            + " ".join(missing))
    out = args.out or default_output(paths[0])
    if args.movie or args.slice is not None:
        return _plot_maps(snaps, paths, dim, args, out)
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


def _plot_maps(snaps, paths, dim, args, out):
    """--movie and --slice: maps of 2-D snapshots or of 3-D snapshots' slabs."""
    frames = map_frames(snaps, paths, dim, args.slice)
    if args.movie:
        if args.reference:
            print("plot: --reference ignored in a movie", file=sys.stderr)
        return plot_movie(frames, args.movie, xlim=args.xlim)
    if len(frames) > 1:
        raise PlotError("--slice draws one snapshot (several: add --movie OUT.gif)")
    r_shock = None
    if args.reference:
        ref = _load_reference(args.reference, "r")
        r_shock = reference_shock_radius(read_header(args.reference), ref)
    return plot_slice(frames[0], out, r_shock, args.xlim)


def main(argv=None):
    """Command line entry point; returns the exit status (0 ok, 2 error)."""
    args = _parser().parse_args(argv)
    try:
        out = _plot(args)
    except (SnapshotError, PlotError, MovieError, CompareError) as err:
        print(f"plot: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        what = err.filename or args.movie or args.out
        print(f"plot: cannot write {what}: {err.strerror}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
