/* output.c -- snapshot rows as text.
 *
 * Every value is written "%.17g", which round-trips a double exactly (so a snapshot
 * can seed a restart bit for bit), separated by one space, a row per line: the
 * text numpy.savetxt(fmt="%.17g") writes, NaN spelled "nan" as Python spells it.
 * The digits of most values come from exact integer arithmetic here (format_g17),
 * the others from snprintf.  The rows are split among the threads; each writes its
 * rows into its own part of the buffer and the parts are then closed up in order,
 * so the text does not depend on the thread count.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "sph.h"

/* Rows from which the threads share them out: a row (a dozen "%.17g") takes most of
 * a microsecond, longer than a particle of the density loop, so the blocks of
 * ROWS_PER_WRITE rows that sph.snapshot formats at a time are worth sharing
 * (PARALLEL_MIN is set for the cheap loops over particles). */
#define FORMAT_PARALLEL_MIN 1024

/* "%.17g" without printf, for the doubles that snapshots hold: glibc's printf
 * converts exactly through multiple-precision arithmetic, a microsecond a value,
 * which made the text a tenth of a Sedov run with individual steps.  A double is
 * x = m 2^-s (m < 2^53); its 17 significant digits are N = m 10^q / 2^s, q = 16 - E,
 * rounded half to even, E the decimal exponent.  For 10^-44 < |x| < 2^52 (q <= 60,
 * s < 250) m 10^q fits 256 bits and N is exact; the other values (zero aside) go
 * to snprintf. */
#define POW10_MAX 60
#define DIGITS 17

struct u256 {
    uint64_t w[4]; /* little-endian 64-bit limbs */
};

static struct u256 pow10_table[POW10_MAX + 1];
#define TENS_BELOW 64
#define TENS_COUNT (TENS_BELOW + 20)
static double tens[TENS_COUNT]; /* 10^-TENS_BELOW .. 10^19 */
static int pow10_ready;

/* a = a * f + 0, f < 2^64; the caller keeps the product below 2^256 */
static void u256_mul_small(struct u256 *a, uint64_t f)
{
    unsigned __int128 carry = 0;
    for (int k = 0; k < 4; k++) {
        carry += (unsigned __int128)a->w[k] * f;
        a->w[k] = (uint64_t)carry;
        carry >>= 64;
    }
}

/* 10^0 .. 10^POW10_MAX; called before the threads share the rows out */
static void init_pow10(void)
{
    if (pow10_ready)
        return;
    struct u256 p = {{1, 0, 0, 0}};
    for (int q = 0; q <= POW10_MAX; q++) {
        pow10_table[q] = p;
        u256_mul_small(&p, 10);
    }
    for (int k = 0; k < TENS_COUNT; k++)
        tens[k] = pow(10.0, k - TENS_BELOW);
    pow10_ready = 1;
}

static inline int bit_of(const struct u256 *a, int b)
{
    return (int)((a->w[b / 64] >> (b % 64)) & 1);
}

/* Whether any of bits 0 .. b-1 of a is set. */
static inline int any_below(const struct u256 *a, int b)
{
    for (int k = 0; k < b / 64; k++)
        if (a->w[k])
            return 1;
    return b % 64 && (a->w[b / 64] & ((UINT64_C(1) << (b % 64)) - 1));
}

/* m 10^q / 2^s rounded half to even, and *truncated rounded down; 0 < s < 250, the
 * result below 2^63. */
static uint64_t scaled_round(uint64_t m, int q, int s, uint64_t *truncated)
{
    struct u256 a = pow10_table[q];
    u256_mul_small(&a, m);
    int limb = s / 64, off = s % 64;
    uint64_t n = a.w[limb] >> off;
    if (off && limb < 3)
        n |= a.w[limb + 1] << (64 - off);
    int half = bit_of(&a, s - 1), sticky = any_below(&a, s - 1);
    *truncated = n;
    return n + (uint64_t)(half && (sticky || (n & 1)));
}

/* The DIGITS = 17 decimal digits of 10^16 <= n < 10^17, two at a time from a table
 * of "00" .. "99": a division by 100 a pair, a third of the divisions by 10. */
static void write_digits(uint64_t n, char digits[DIGITS])
{
    static const char pairs[] = "00010203040506070809101112131415161718192021222324"
                                "25262728293031323334353637383940414243444546474849"
                                "50515253545556575859606162636465666768697071727374"
                                "75767778798081828384858687888990919293949596979899";
    for (int k = DIGITS - 2; k > 0; k -= 2, n /= 100)
        memcpy(&digits[k], &pairs[2 * (n % 100)], 2);
    digits[0] = (char)('0' + n);
}

/* floor(log10 x) for 2^b <= x < 2^(b+1), or one less or more (significant_digits
 * corrects it): floor(b log10 2), 1262611 / 2^22 being log10 2 to 8e-9, and one
 * more where x reaches the next power of ten, as a double
 * (10^-59 .. 10^16 for s = 1 .. 249: 2^-197 <= x < 2^52).  With log10 and the
 * digits one at a time a Sedov snapshot's value took 118 ns, now 64 ns. */
static inline int decimal_exponent(double ax, int b)
{
    int e = (int)(((long long)b * 1262611) >> 22);
    return e + (ax >= tens[e + 1 + TENS_BELOW]);
}

/* The 17 significant digits of x = m 2^-s and its decimal exponent (of the digits
 * as rounded, as %g's X); returns 0, or -1 when x is outside the exact range. */
static int significant_digits(double x, uint64_t m, int s, char digits[DIGITS], int *exponent)
{
    const uint64_t lo = UINT64_C(10000000000000000), hi = 10 * lo; /* 10^16, 10^17 */
    if (s >= 250)
        return -1;
    int e = decimal_exponent(fabs(x), 52 - s);
    for (int tries = 0; tries < 3; tries++) {
        int q = DIGITS - 1 - e;
        if (q < 0 || q > POW10_MAX)
            return -1;
        uint64_t truncated, n = scaled_round(m, q, s, &truncated);
        if (n >= hi) { /* e too small, or the digits round up to 10^17 */
            e++;
        } else if (truncated < lo) { /* e too large (decimal_exponent's guess) */
            e--;
        } else {
            write_digits(n, digits);
            *exponent = e;
            return 0;
        }
    }
    return -1;
}

/* %g's layout of the digits: fixed point for -4 <= X < 17, else d.ddde+XX; trailing
 * zeros of the fraction dropped, and the point with them. */
static int layout_g17(int negative, const char digits[DIGITS], int x, char *out)
{
    char *p = out;
    int last = DIGITS - 1;
    if (negative)
        *p++ = '-';
    if (x >= -4 && x < DIGITS) {
        int point = x >= 0 ? x : -1; /* digits[0..point] before the point */
        while (last > point && digits[last] == '0')
            last--;
        if (x >= 0) {
            memcpy(p, digits, (size_t)x + 1);
            p += x + 1;
        } else {
            *p++ = '0';
        }
        if (last > point) {
            *p++ = '.';
            for (int k = x; k < -1; k++)
                *p++ = '0';
            memcpy(p, digits + point + 1, (size_t)(last - point));
            p += last - point;
        }
    } else {
        while (last > 0 && digits[last] == '0')
            last--;
        *p++ = digits[0];
        if (last > 0) {
            *p++ = '.';
            memcpy(p, digits + 1, (size_t)last);
            p += last;
        }
        *p++ = 'e';
        *p++ = x < 0 ? '-' : '+';
        int ax = abs(x);
        if (ax >= 100)
            *p++ = (char)('0' + ax / 100);
        *p++ = (char)('0' + ax / 10 % 10);
        *p++ = (char)('0' + ax % 10);
    }
    return (int)(p - out);
}

static int format_g17(double x, char *out)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    int negative = (int)(bits >> 63), biased = (int)((bits >> 52) & 0x7ff);
    uint64_t fraction = bits & ((UINT64_C(1) << 52) - 1);
    if (biased == 0 && fraction == 0) {
        memcpy(out, negative ? "-0" : "0", 2);
        return 1 + negative;
    }
    char digits[DIGITS];
    int exponent, s = 1075 - biased;
    if (biased != 0 && biased != 0x7ff && s > 0 &&
        significant_digits(x, fraction | (UINT64_C(1) << 52), s, digits, &exponent) == 0)
        return layout_g17(negative, digits, exponent, out);
    return snprintf(out, ROW_VALUE_WIDTH, "%.17g", x);
}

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
            p += format_g17(row[c], p);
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
    init_pow10();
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
