"""L1 errors of an SPH snapshot against an exact reference solution.

    python -m sph.compare SNAPSHOT REFERENCE [--window a b] [--max L1]
                          [--columns rho v P] [--binned NBINS]

1-D (snapshot and reference both have ``x``): each reference column is interpolated
linearly at the particle positions (repeated x at discontinuities are fine), and
L1(q) = mean over the particles with a <= x <= b of |q_i - q_ref(x_i)|.

3-D radial (snapshot has ``r`` and ``vr``, reference has ``r``): rho, P and vr are
compared for r <= 1.2 r_s, particle by particle (default) or, with ``--binned NBINS``,
as means in equal-width radial bins on 0..1.2 r_s against the reference at the bin
centres (L1 = mean over the non-empty bins). r_s is the reference's ``# shock_radius``
header value, else the radius of its maximum density. The shock radius measured from
the particles is also reported (see ``shock_radius_estimates``).

2-D snapshots have no exact reference (exit status 2). ``--max`` gives exit status 1
when any L1 exceeds it; an unreadable file gives a one-line message and exit status 2.

Imports no compiled code.
"""
import argparse
import sys

import numpy as np

from sph.snapshot import SnapshotError, read_snapshot

DEFAULT_WINDOW = (-0.25, 0.25)
COLUMNS_1D = ("rho", "v", "P")
COLUMNS_RADIAL = ("rho", "P", "vr")
RADIAL_EXTENT = 1.2     # radial comparison reaches 1.2 r_s
SHOCK_BIN_WIDTH = 0.01  # radial bin width of the measured shock radius


class CompareError(ValueError):
    """Inputs that cannot be compared (wrong columns, no particles in range)."""


def load(path):
    """read_snapshot, with every read failure turned into a SnapshotError naming path."""
    try:
        return read_snapshot(path)
    except SnapshotError:
        raise
    except (OSError, ValueError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else err
        raise SnapshotError(f"{path}: {reason}") from None


def dimension(cols):
    """Number of space dimensions of a snapshot, from its coordinate columns."""
    return 3 if "z" in cols else 2 if "y" in cols else 1


def interp_reference(coord, ref_coord, ref_values):
    """Reference interpolated linearly at coord (ref_coord non-decreasing)."""
    return np.interp(coord, ref_coord, ref_values)


def l1_errors(coord, values, ref_coord, ref_cols, columns):
    """{column: mean |values[column] - reference(coord)|} for the given columns."""
    return {c: float(np.mean(np.abs(values[c] - interp_reference(coord, ref_coord,
                                                                 ref_cols[c]))))
            for c in columns}


def _check_columns(cols, columns, what):
    missing = [c for c in columns if c not in cols]
    if missing:
        raise CompareError(f"{what} has no column(s) {' '.join(missing)}")


def _select(cols, mask, columns):
    if not mask.any():
        raise CompareError("no particles in the comparison range")
    return {c: cols[c][mask] for c in columns}


def window_mask(x, window=DEFAULT_WINDOW):
    """Particles with window[0] <= x <= window[1]."""
    return (x >= window[0]) & (x <= window[1])


def l1_1d(snap_cols, ref_cols, window=DEFAULT_WINDOW, columns=COLUMNS_1D):
    """1-D L1 errors {column: L1} over the particles inside window."""
    _check_columns(snap_cols, ("x",) + tuple(columns), "snapshot")
    _check_columns(ref_cols, ("x",) + tuple(columns), "reference")
    mask = window_mask(snap_cols["x"], window)
    sel = _select(snap_cols, mask, ("x",) + tuple(columns))
    return l1_errors(sel["x"], sel, ref_cols["x"], ref_cols, columns)


def reference_shock_radius(ref_header, ref_cols):
    """``# shock_radius`` of the reference header, else the radius of its max density."""
    if "shock_radius" in ref_header:
        try:
            return float(ref_header["shock_radius"].split()[0])
        except (ValueError, IndexError):
            raise CompareError(
                f"bad '# shock_radius {ref_header['shock_radius']}' header line") from None
    return float(ref_cols["r"][np.argmax(ref_cols["rho"])])


def extend_reference(ref_cols, r_s, r_max, rho_ambient=1.0):
    """Reference extended by the undisturbed state (rho_ambient, P = vr = 0) beyond
    r_s when it stops short of r_max; returned unchanged otherwise."""
    r = ref_cols["r"]
    if r[-1] >= r_max:
        return ref_cols
    outside = {c: np.zeros(2) for c in ref_cols}
    outside["r"] = np.array([max(r_s, r[-1]), r_max])
    outside["rho"][:] = rho_ambient
    return {c: np.concatenate([ref_cols[c], outside[c]]) for c in ref_cols}


def binned_means(r, values, edges):
    """(bin centres, {name: mean in bin}, counts) for equal-width bins ``edges``.

    Particles outside [edges[0], edges[-1]] are ignored; empty bins give NaN.
    """
    nbins = len(edges) - 1
    width = (edges[-1] - edges[0]) / nbins
    k = np.floor((r - edges[0]) / width).astype(int)
    k[r == edges[-1]] = nbins - 1
    inside = (k >= 0) & (k < nbins)
    counts = np.bincount(k[inside], minlength=nbins)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = {name: np.bincount(k[inside], weights=v[inside], minlength=nbins) / counts
                 for name, v in values.items()}
    return 0.5 * (edges[:-1] + edges[1:]), means, counts


def radial_errors(snap_cols, ref_cols, r_s, nbins=None, columns=COLUMNS_RADIAL):
    """3-D radial L1 errors {column: L1} for r <= 1.2 r_s.

    nbins=None: particle by particle; else means in nbins equal bins on 0..1.2 r_s
    compared with the reference at the bin centres, averaged over non-empty bins.
    """
    _check_columns(snap_cols, ("r",) + tuple(columns), "snapshot")
    _check_columns(ref_cols, ("r",) + tuple(columns), "reference")
    r_max = RADIAL_EXTENT * r_s
    sel = _select(snap_cols, snap_cols["r"] <= r_max, ("r",) + tuple(columns))
    if nbins is None:
        return l1_errors(sel["r"], sel, ref_cols["r"], ref_cols, columns)
    edges = np.linspace(0.0, r_max, int(nbins) + 1)
    centres, means, counts = binned_means(sel["r"], sel, edges)
    full = counts > 0
    return l1_errors(centres[full], {c: means[c][full] for c in columns},
                     ref_cols["r"], ref_cols, columns)


def shock_radius_estimates(r, rho, rho_ambient=1.0, bin_width=SHOCK_BIN_WIDTH):
    """Shock radius measured from particles (bins of bin_width from r = 0 outwards).

    peak: centre of the bin with the highest mean density; peak_rho: that mean;
    half_max: where the binned density, going outwards from the peak, first drops
    below (peak_rho + rho_ambient)/2, interpolated linearly between bin centres
    (NaN if it never does). Empty bins are skipped.
    """
    nbins = max(1, int(np.ceil(np.max(r) / bin_width)))
    centres, means, counts = binned_means(r, {"rho": rho},
                                          bin_width * np.arange(nbins + 1))
    centres, dens = centres[counts > 0], means["rho"][counts > 0]
    ipeak = int(np.argmax(dens))
    peak_rho = float(dens[ipeak])
    half = 0.5 * (peak_rho + rho_ambient)
    below = np.nonzero(dens[ipeak + 1:] < half)[0]
    half_max = np.nan
    if below.size:
        k = ipeak + 1 + below[0]
        frac = (half - dens[k - 1]) / (dens[k] - dens[k - 1])
        half_max = float(centres[k - 1] + frac * (centres[k] - centres[k - 1]))
    return {"peak": float(centres[ipeak]), "half_max": half_max, "peak_rho": peak_rho}


def _compare_1d(snap_cols, ref_cols, args):
    columns = tuple(args.columns or COLUMNS_1D)
    errors = l1_1d(snap_cols, ref_cols, tuple(args.window), columns)
    n = int(np.count_nonzero(window_mask(snap_cols["x"], args.window)))
    print(f"1-D: {n} particles with {args.window[0]:g} <= x <= {args.window[1]:g}")
    return errors


def _compare_radial(snap_cols, ref_header, ref_cols, args):
    columns = tuple(args.columns or COLUMNS_RADIAL)
    _check_columns(ref_cols, ("r", "rho"), "reference")
    r_s = reference_shock_radius(ref_header, ref_cols)
    r_max = RADIAL_EXTENT * r_s
    beyond = ref_cols["r"][-1] > r_s
    rho_ambient = float(ref_cols["rho"][-1]) if beyond else 1.0
    if ref_cols["r"][-1] < r_max:
        print(f"note: reference ends at r = {ref_cols['r'][-1]:.4g}; undisturbed state "
              f"(rho = {rho_ambient:g}, P = vr = 0) assumed beyond r_s")
        ref_cols = extend_reference(ref_cols, r_s, r_max, rho_ambient)
    errors = radial_errors(snap_cols, ref_cols, r_s, args.binned, columns)
    n = int(np.count_nonzero(snap_cols["r"] <= r_max))
    mode = f"{args.binned} radial bins" if args.binned else "particle by particle"
    print(f"3-D radial, {mode}: {n} particles with r <= {RADIAL_EXTENT} r_s "
          f"= {r_max:.4f}")
    _report_shock(snap_cols, ref_cols, r_s, rho_ambient)
    return errors


def _report_shock(snap_cols, ref_cols, r_s, rho_ambient):
    est = shock_radius_estimates(snap_cols["r"], snap_cols["rho"], rho_ambient)
    print(f"shock radius: exact r_s = {r_s:.4f}")
    for key, name in (("peak", "peak-density bin"), ("half_max", "outer half maximum")):
        print(f"shock radius: {name} = {est[key]:.4f} "
              f"(relative error {(est[key] - r_s) / r_s:+.3e}, "
              f"bin width {SHOCK_BIN_WIDTH})")
    exact_peak = float(np.max(ref_cols["rho"]))
    print(f"peak density: binned {est['peak_rho']:.4f} / exact {exact_peak:.4f} "
          f"= {est['peak_rho'] / exact_peak:.4f}")


def _parser():
    p = argparse.ArgumentParser(prog="sph compare", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("snapshot")
    p.add_argument("reference")
    p.add_argument("--window", nargs=2, type=float, metavar=("A", "B"),
                   default=list(DEFAULT_WINDOW), help="1-D: compare A <= x <= B")
    p.add_argument("--max", type=float, metavar="L1", dest="max_l1",
                   help="exit status 1 if any L1 exceeds this")
    p.add_argument("--columns", nargs="+", metavar="NAME",
                   help="columns to compare (default rho v P in 1-D, rho P vr in 3-D)")
    p.add_argument("--binned", type=int, metavar="NBINS",
                   help="3-D: compare means in NBINS radial bins on 0..1.2 r_s")
    return p


def _compare(args):
    snap_header, snap_cols = load(args.snapshot)
    if dimension(snap_cols) == 2:
        raise CompareError(f"{args.snapshot}: 2-D snapshot; compare has no 2-D "
                           "(Kelvin-Helmholtz) reference, plot it with sph.plot")
    ref_header, ref_cols = load(args.reference)
    try:
        if {"r", "vr"} <= set(snap_cols) and "r" in ref_cols:
            return _compare_radial(snap_cols, ref_header, ref_cols, args)
        if dimension(snap_cols) == 1 and "x" in ref_cols:
            return _compare_1d(snap_cols, ref_cols, args)
    except CompareError as err:
        raise CompareError(f"{args.snapshot} vs {args.reference}: {err}") from None
    raise CompareError(f"{args.snapshot} (columns {' '.join(snap_cols)}) and "
                       f"{args.reference} (columns {' '.join(ref_cols)}) do not match: "
                       "need 1-D x/x or 3-D r,vr/r")


def main(argv=None):
    """Command line entry point; returns the exit status (0 ok, 1 over --max, 2 error)."""
    args = _parser().parse_args(argv)
    if args.binned is not None and args.binned < 1:
        print("compare: --binned needs a positive number of bins", file=sys.stderr)
        return 2
    try:
        errors = _compare(args)
    except (SnapshotError, CompareError) as err:
        print(f"compare: {err}", file=sys.stderr)
        return 2
    for column, value in errors.items():
        print(f"L1({column}) = {value:.3e}")
    over = {c: v for c, v in errors.items()
            if args.max_l1 is not None and not v <= args.max_l1}
    for column, value in over.items():
        print(f"compare: L1({column}) = {value:.3e} exceeds --max {args.max_l1:.3e}",
              file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
