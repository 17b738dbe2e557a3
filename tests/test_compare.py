"""sph.compare and sph.plot on synthetic snapshots (no compiled code needed)."""
import numpy as np
import pytest

from sph import compare, plot
from sph.snapshot import read_snapshot, write_snapshot, write_table

PARAMS = {"Gamma": "1.666666666666667"}
# Values are written with %.10e, so a round trip changes them by ~1e-10 relative.
ROUND_TRIP = 1e-9


def _write(path, columns, data, time=0.1, options="TEST"):
    write_snapshot(str(path), columns, np.column_stack(data), time, 1, options, PARAMS)
    return str(path)


def _ref_1d(path):
    """Piecewise-linear 1-D reference with a jump (repeated x) at x = 0.1."""
    x = np.array([-0.5, 0.0, 0.1, 0.1, 0.5])
    rho = np.array([1.0, 0.5, 0.4, 0.25, 0.25])
    v = np.array([0.0, 0.5, 0.6, 0.0, 0.0])
    P = np.array([1.0, 0.4, 0.3, 0.1, 0.1])
    write_table(str(path), np.column_stack([x, v, rho, P]),
                "time 0.1\ncolumns x v rho P")
    return str(path)


def _snap_1d(path, ref_path, rho_offset=0.0, offset_where=None, alpha=False):
    """Particles exactly on the reference, plus rho_offset where offset_where(x)."""
    _, ref = read_snapshot(ref_path)
    x = np.linspace(-0.45, 0.45, 181) + 1e-4  # no particle exactly on the jump
    cols = {c: np.interp(x, ref["x"], ref[c]) for c in ("v", "rho", "P")}
    where = np.ones_like(x, bool) if offset_where is None else offset_where(x)
    cols["rho"] = cols["rho"] + rho_offset * where
    u = cols["P"] / (2.0 / 3.0 * cols["rho"])
    names, data = ["x", "v", "rho", "u", "P"], [x, cols["v"], cols["rho"], u, cols["P"]]
    if alpha:
        names, data = names + ["alpha"], data + [np.full_like(x, 0.5)]
    return _write(path, names, data)


@pytest.fixture
def ref1(tmp_path):
    return _ref_1d(tmp_path / "solution.txt")


def _l1(snap, ref, **kw):
    return compare.l1_1d(read_snapshot(snap)[1], read_snapshot(ref)[1], **kw)


def test_equal_gives_zero(tmp_path, ref1):
    errors = _l1(_snap_1d(tmp_path / "s.txt", ref1), ref1)
    assert set(errors) == {"rho", "v", "P"}
    # particles lie on the linear pieces: only the %.10e round trip remains
    assert max(errors.values()) < ROUND_TRIP


def test_known_offset(tmp_path, ref1):
    errors = _l1(_snap_1d(tmp_path / "s.txt", ref1, rho_offset=0.01), ref1)
    # every particle is off by exactly 0.01 in rho, up to the round trip
    assert errors["rho"] == pytest.approx(0.01, abs=ROUND_TRIP)
    assert errors["v"] < ROUND_TRIP and errors["P"] < ROUND_TRIP


def test_window_respected(tmp_path, ref1):
    outside = _snap_1d(tmp_path / "s.txt", ref1, rho_offset=1.0,
                       offset_where=lambda x: np.abs(x) > 0.3)
    # the offset particles lie outside the default window -0.25..0.25
    assert _l1(outside, ref1)["rho"] < ROUND_TRIP
    # in window 0..0.45 only the particles with x > 0.3 are off, by exactly 1
    x = read_snapshot(outside)[1]["x"]
    sel = (x >= 0) & (x <= 0.45)
    expected = np.count_nonzero(sel & (x > 0.3)) / np.count_nonzero(sel)
    assert _l1(outside, ref1, window=(0.0, 0.45))["rho"] == pytest.approx(
        expected, abs=ROUND_TRIP)


def test_cli_max_exit_codes(tmp_path, ref1, capsys):
    snap = _snap_1d(tmp_path / "s.txt", ref1, rho_offset=0.01)
    assert compare.main([snap, ref1, "--max", "0.02"]) == 0  # L1(rho) = 0.01 < 0.02
    out = capsys.readouterr().out
    # x = -0.4499 + 0.005 k: k = 40..139 lie in -0.25..0.25
    assert "L1(rho) = 1.000e-02" in out and "100 particles" in out
    assert compare.main([snap, ref1, "--max", "0.005"]) == 1  # 0.01 > 0.005
    assert "L1(rho)" in capsys.readouterr().err
    assert compare.main([snap, ref1, "--max", "0.005", "--columns", "v", "P"]) == 0


@pytest.mark.parametrize("content", ["garbage\n1 2 3\n", "# columns x v\n1 2 3\n",
                                     "# columns x v rho P\n1 2 x 4\n"])
def test_malformed_file_exit_2(tmp_path, ref1, capsys, content):
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    assert compare.main([str(bad), ref1]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_missing_file_and_2d_exit_2(tmp_path, ref1, capsys):
    assert compare.main([str(tmp_path / "nope.txt"), ref1]) == 2
    assert "nope.txt" in capsys.readouterr().err
    snap2 = _snap_2d(tmp_path / "kh_1.txt")
    assert compare.main([snap2, ref1]) == 2
    assert "no 2-D" in capsys.readouterr().err


R_S = 0.3


def _profile(r, inside=None):
    """Linear inside the 'shock' at r = 0.3 (rho 1 -> 4), undisturbed outside."""
    inside = r < R_S if inside is None else inside
    return {"rho": np.where(inside, 1.0 + 3.0 * r / R_S, 1.0),
            "P": np.where(inside, 2.0 * r / R_S, 0.0),
            "vr": np.where(inside, 1.5 * r / R_S, 0.0)}


def _ref_radial(path, header_radius=True):
    """Exact-style radial reference: r repeated at the jump, ambient out to 0.8."""
    r_in, r_out = np.linspace(0, R_S, 31), np.linspace(R_S, 0.8, 11)
    prof = {c: np.concatenate([_profile(r_in, True)[c], _profile(r_out, False)[c]])
            for c in ("vr", "rho", "P")}
    header = "time 0.04\n" + (f"shock_radius {R_S}\n" if header_radius else "")
    data = np.column_stack([np.concatenate([r_in, r_out]), prof["vr"], prof["rho"],
                            prof["P"]])
    write_table(str(path), data, header + "columns r vr rho P")
    return str(path)


def _snap_3d(path, n=40000):
    pos = np.random.default_rng(1).uniform(-0.5, 0.5, (n, 3))
    r = np.linalg.norm(pos, axis=1)
    prof = _profile(r)
    vel = pos / np.maximum(r, 1e-30)[:, None] * prof["vr"][:, None]
    u = prof["P"] / (2.0 / 3.0 * prof["rho"])
    return _write(path, "x y z vx vy vz rho u P r vr".split(),
                  [*pos.T, *vel.T, prof["rho"], u, prof["P"], r, prof["vr"]], 0.04)


def _snap_2d(path, n=400):
    x, y = np.random.default_rng(2).uniform(0, 1, (2, n))
    rho = np.where(np.abs(y - 0.5) < 0.25, 2.0, 1.0)
    zeros = np.zeros(n)
    return _write(path, "x y vx vy rho u P".split(),
                  [x, y, zeros, zeros, rho, 3.75 / rho, np.full(n, 2.5)], 1.0)


def test_shock_radius_estimates(tmp_path):
    _, cols = read_snapshot(_snap_3d(tmp_path / "sedov_4.txt"))
    est = compare.shock_radius_estimates(cols["r"], cols["rho"], rho_ambient=1.0)
    width = compare.SHOCK_BIN_WIDTH
    # the jump is at a bin edge: the peak bin centre is half a bin inside it, and the
    # half-maximum crossing lies between the two bin centres around it
    assert abs(est["peak"] - R_S) <= width
    assert abs(est["half_max"] - R_S) <= width
    # the peak bin [0.29, 0.30] averages rho = 1 + 10 r there: between 3.9 and 4
    assert 3.85 < est["peak_rho"] <= 4.0


def test_radial_errors(tmp_path):
    _, cols = read_snapshot(_snap_3d(tmp_path / "sedov_4.txt"))
    _, ref = read_snapshot(_ref_radial(tmp_path / "sedov_raw"))
    errors = compare.radial_errors(cols, ref, R_S)
    # particles lie on the linear pieces of the reference: only round trip remains
    assert max(errors.values()) < 1e-8
    binned = compare.radial_errors(cols, ref, R_S, nbins=36)
    # bins of 0.01 with edges on the jump: a bin mean of a linear profile misses the
    # centre value by much less than half a bin times the slope (10 for rho)
    assert max(binned.values()) < 0.05


def test_cli_radial(tmp_path, capsys):
    snap = _snap_3d(tmp_path / "sedov_4.txt")
    for header_radius in (True, False):  # r_s from the header or the density maximum
        ref = _ref_radial(tmp_path / "sedov_raw", header_radius)
        assert compare.main([snap, ref, "--max", "1e-6"]) == 0
        out = capsys.readouterr().out
        assert "exact r_s = 0.3000" in out and "L1(vr)" in out
    assert compare.main([snap, ref, "--binned", "36", "--max", "0.05"]) == 0


def _png_ok(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_plot_1d(tmp_path, ref1):
    a = _snap_1d(tmp_path / "shocktube_10.txt", ref1)
    b = _snap_1d(tmp_path / "shock_ac_10.txt", ref1, rho_offset=0.02, alpha=True)
    assert plot.main([a, b, "--reference", ref1, "--labels", "std", "ac"]) == 0
    assert _png_ok(tmp_path / "shocktube_10.png")  # default name from the first file


def test_plot_1d_shows_the_reference_range(tmp_path, ref1, monkeypatch):
    """Issue 14: particles that fly out of the free ends (here to x = -0.74 and 0.59)
    do not widen the 1-D plot: by default x spans the reference, and only particles
    inside it are drawn (so the y axes scale to them); --all shows every particle."""
    a = _snap_1d(tmp_path / "shocktube_10.txt", ref1)
    header, cols = read_snapshot(a)
    cols = dict(cols, x=np.concatenate([cols["x"], [-0.74, 0.59]]),
                **{c: np.concatenate([cols[c], [0.01, 0.01]]) for c in cols if c != "x"})
    figures = []
    monkeypatch.setattr(plot, "_save", lambda fig, out: figures.append(fig) or out)
    ref = read_snapshot(ref1)[1]
    plot.plot_1d([(header, cols)], ["std"], "unused.png", ref)
    plot.plot_1d([(header, cols)], ["std"], "unused.png", ref, every_particle=True)
    default, every = (fig.axes[0] for fig in figures)
    assert default.get_xlim() == (ref["x"].min(), ref["x"].max())
    drawn = default.lines[0].get_xdata()
    assert drawn.min() >= ref["x"].min() and drawn.max() <= ref["x"].max()
    assert default.get_ylim()[0] > 0.05  # the two outliers' rho = 0.01 are not drawn
    assert every.get_xlim()[0] < -0.74 and every.get_xlim()[1] > 0.59
    assert len(every.lines[0].get_xdata()) == len(cols["x"])


def test_plot_2d(tmp_path):
    snaps = [_snap_2d(tmp_path / f"{name}_1.txt") for name in ("kh", "kh2", "kh3")]
    assert plot.main([snaps[0]]) == 0
    assert _png_ok(tmp_path / "kh_1.png")
    out = str(tmp_path / "strip.png")
    assert plot.main(snaps + ["--strip", "--out", out]) == 0
    assert _png_ok(out)
    assert plot.main(snaps) == 2  # several 2-D snapshots need --strip


def test_plot_3d(tmp_path):
    snap = _snap_3d(tmp_path / "sedov_4.txt")
    ref = _ref_radial(tmp_path / "sedov_raw")
    out = str(tmp_path / "sedov.png")
    assert plot.main([snap, "--reference", ref, "--out", out]) == 0
    assert _png_ok(out)


def test_plot_bad_file(tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("not a snapshot\n")
    assert plot.main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "Traceback" not in err
