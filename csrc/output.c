/* output.c -- snapshot rows as text.
 *
 * Every value is written "%.17g", which round-trips a double exactly (so a snapshot
 * can seed a restart bit for bit), separated by one space, a row per line: the
 * text numpy.savetxt(fmt="%.17g") writes, NaN spelled "nan" as Python spells it.
 * Formatting is the slowest part of writing a snapshot, so the rows are split among
 * the threads; each writes its rows into its own part of the buffer and the parts
 * are then closed up in order, so the text does not depend on the thread count.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "sph.h"

/* Rows from which the threads share them out: a row (a dozen "%.17g") takes a few
 * microseconds, longer than a particle of the density loop, so the blocks of
 * ROWS_PER_WRITE rows that sph.snapshot formats at a time are worth sharing
 * (PARALLEL_MIN is set for the cheap loops over particles). */
#define FORMAT_PARALLEL_MIN 1024

static size_t format_row(const double *row, int ncol, char *out)
{
    char *p = out;
    for (int c = 0; c < ncol; c++) {
        if (c > 0)
            *p++ = ' ';
        if (isnan(row[c])) {
            memcpy(p, "nan", 3);
            p += 3;
        } else {
            p += snprintf(p, ROW_VALUE_WIDTH, "%.17g", row[c]);
        }
    }
    *p++ = '\n';
    return (size_t)(p - out);
}

/* Rows [0, nrow) of the row-major nrow x ncol table into buf, which holds at least
 * format_rows_capacity(nrow, ncol) bytes; returns the length of the text. */
size_t format_rows(const double *data, int nrow, int ncol, char *buf)
{
    size_t row_cap = format_rows_capacity(1, ncol);
    size_t length = 0;
#pragma omp parallel if (nrow >= FORMAT_PARALLEL_MIN) default(none) \
    shared(data, nrow, ncol, buf, row_cap, length)
    {
#ifdef _OPENMP
        int me = omp_get_thread_num(), nthreads = omp_get_num_threads();
#else
        int me = 0, nthreads = 1;
#endif
        int lo = (int)((long long)nrow * me / nthreads);
        int hi = (int)((long long)nrow * (me + 1) / nthreads);
        char *part = buf + (size_t)lo * row_cap;
        size_t n = 0;
        for (int r = lo; r < hi; r++)
            n += format_row(data + (size_t)r * (size_t)ncol, ncol, part + n);
        /* close up the parts in thread order: each moves left, after the one before */
        for (int t = 0; t < nthreads; t++) {
#pragma omp barrier
            if (t == me) {
                memmove(buf + length, part, n);
                length += n;
            }
        }
    }
    return length;
}

size_t format_rows_capacity(int nrow, int ncol)
{
    return (size_t)nrow * ((size_t)ncol * ROW_VALUE_WIDTH + 1);
}
