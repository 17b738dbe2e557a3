"""Snapshot text from the C formatter (csrc/output.c) is byte for byte what
numpy.savetxt(fmt="%.17g") writes, whatever the thread count, and reads back exactly."""
import io
import os
import subprocess
import sys

import numpy as np

from conftest import SEDOV_PLAIN as OPT
from sph.snapshot import read_snapshot, write_snapshot


def awkward_table(nrow, ncol, seed=3):
    """Doubles over the whole exponent range, with the values a formatter gets wrong
    first: NaN of both signs, infinities, -0, subnormals, exact powers of ten."""
    rng = np.random.default_rng(seed)
    table = rng.standard_normal((nrow, ncol)) * 10.0 ** rng.integers(-310, 308, (nrow, ncol))
    specials = [np.nan, -np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, 2.2250738585072014e-308,
                1e16, 1e-5, 0.1, 1.0 / 3.0, -1.7976931348623157e308]
    table[0, :] = np.resize(specials, ncol)
    return table


def savetxt_bytes(table):
    out = io.BytesIO()
    np.savetxt(out, table, fmt="%.17g")
    return out.getvalue()


def test_format_table_matches_savetxt(build):
    module = build(OPT).module()
    # more rows than PARALLEL_MIN, so the threads split the rows
    table = awkward_table(module.PARALLEL_MIN_PARTICLES + 1234, 13)
    assert module.format_table(table) == savetxt_bytes(table)
    assert module.format_table(table[:1]) == savetxt_bytes(table[:1])
    assert module.format_table(np.empty((0, 13))) == b""


def test_format_table_same_for_one_and_two_threads(build, tmp_path):
    table = awkward_table(20000, 7)
    np.save(tmp_path / "table.npy", table)
    script = ("import sys, numpy as np; from sph import _sph; "
              "sys.stdout.buffer.write(_sph.format_table(np.load('table.npy')))")
    texts = []
    for threads in ("1", "2"):
        env = build(OPT).env(OMP_NUM_THREADS=threads)
        result = subprocess.run([sys.executable, "-c", script], env=env,
                                capture_output=True, check=True, cwd=tmp_path)
        texts.append(result.stdout)
    assert texts[0] == texts[1] == savetxt_bytes(table)


def test_snapshot_written_in_c_is_the_numpy_one(build, tmp_path):
    module = build(OPT).module()
    table = awkward_table(5000, 4)
    args = (["x", "v", "rho", "P"], table, 0.25, 17, "THREE_D_SEDOV", {"Ngrid": "8"})
    write_snapshot(tmp_path / "c.txt", *args, format_table=module.format_table)
    write_snapshot(tmp_path / "numpy.txt", *args)
    assert (tmp_path / "c.txt").read_bytes() == (tmp_path / "numpy.txt").read_bytes()
    header, columns = read_snapshot(tmp_path / "c.txt")
    assert header["step"] == "17"
    np.testing.assert_array_equal(columns["rho"], table[:, 2])  # %.17g round-trips
