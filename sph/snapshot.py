"""Snapshot text files: write them whole (temporary file, then rename), read them back.

Format (DESIGN.md "Outputs"): ``#`` header lines first, then whitespace-separated
columns. Header lines are ``# <key> <value...>``; the keys written are

    # sph snapshot
    # time 0.1
    # step 412
    # options ONE_D_SHOCKTUBE OMP=2 SYSTYPE=with_omp
    # param <Key> <value>          (one line per parameter, as read)
    # columns x v rho u P [extra columns]

Reading imports no compiled code, so exact solutions, compare and plots work on a
machine where nothing is built.
"""
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


class SnapshotError(ValueError):
    """A snapshot or reference file that cannot be read as one."""


def write_snapshot(path, columns, data, time, step, options, params, extra_header=(),
                   format_table=None):
    """Write ``data`` with ``columns`` names atomically to ``path``: an N x ncol array,
    or an iterator of such arrays, blocks of rows written one after the other (so
    that the whole table need never be in memory).

    The file is first written to a temporary file in the same folder and then renamed,
    so a crash or Ctrl-C never leaves a truncated snapshot behind.  ``format_table``,
    when given, is the compiled core's formatter (sph._sph.format_table): the same text
    as numpy.savetxt(fmt="%.17g"), many times faster.
    """
    lines = ["sph snapshot", f"time {time!r}", f"step {step}", f"options {options}"]
    lines += [f"param {key} {value}" for key, value in params.items()]
    lines += list(extra_header)
    lines.append("columns " + " ".join(columns))
    header = "\n".join(lines)
    blocks = data if isinstance(data, Iterator) else [data]
    with atomic_file(path, "wb") as f:
        f.write(("# " + header.replace("\n", "\n# ") + "\n").encode())
        for block in blocks:
            block = np.ascontiguousarray(block, dtype=float)
            if block.ndim != 2 or block.shape[1] != len(columns):
                raise ValueError(f"data has shape {block.shape}, expected (N, {len(columns)})")
            for first in range(0, len(block), ROWS_PER_WRITE):
                rows = block[first:first + ROWS_PER_WRITE]
                if format_table is None:
                    np.savetxt(f, rows, fmt="%.17g")
                else:
                    f.write(format_table(rows))


# rows formatted at a time: bounds the text held in memory, and (sph.run) the rows
ROWS_PER_WRITE = 1 << 12


@contextmanager
def atomic_file(path, mode="w"):
    """Open a temporary file beside `path` and rename it to `path` once the block
    finishes: readers see the old file or the whole new one, never a truncated one."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp_", dir=folder)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_table(path, data, header, fmt="%.10e"):
    """Write a numeric table with a ``#`` header to ``path``, whole (atomic_file).

    Snapshots use fmt "%.17g": every double round-trips exactly, so a snapshot can
    seed a restart that continues bit for bit."""
    with atomic_file(path) as f:
        np.savetxt(f, data, fmt=fmt, header=header, comments="# ")


def read_header(path):
    """Return the header of a snapshot or reference file as a dict of key -> str.

    ``param`` lines are gathered in a nested dict under ``"params"``.
    """
    header = {"params": {}}
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                break
            words = line[1:].split(None, 1)
            if not words:
                continue
            key = words[0]
            value = words[1].strip() if len(words) > 1 else ""
            if key == "param":
                name, _, pvalue = value.partition(" ")
                header["params"][name] = pvalue.strip()
            else:
                header[key] = value
    return header


def read_snapshot(path):
    """Read a snapshot or reference file; return (header dict, dict column -> array).

    Column names come from the ``# columns`` header line.
    """
    header = read_header(path)
    if "columns" not in header:
        raise SnapshotError(f"{path}: no '# columns ...' header line; is it an sph output?")
    names = header["columns"].split()
    data = np.loadtxt(path, comments="#", ndmin=2)
    if data.shape[1] != len(names):
        raise SnapshotError(
            f"{path}: header names {len(names)} columns but the data has {data.shape[1]}")
    return header, {name: data[:, k] for k, name in enumerate(names)}
