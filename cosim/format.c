/*
 * The CSV writer's number formatting, compiled: each double as the shortest decimal that reads
 * back as the same double, the nearest to it where several are as short, in the layout of
 * Python's repr (fixed notation for exponents -4 < decpt <= 16, ".0" after whole numbers,
 * else d.ddde+XX).  Python's repr, map and join cost 0.6 us per value; this costs a tenth.
 *
 * The digits come from Ulf Adams' Ryu (PLDI 2018), its d2s.c without the small-integer shortcut
 * (whose digits are the same): two 128-bit products per number from the power-of-five tables
 * of cosim/shortest.py, then trailing digits removed while the interval of the numbers that
 * round to the double still holds the shortened one.  tests/test_recording.py checks it against
 * repr on random bit patterns, the boundaries and every exponent.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "cs_pow5.h"

#if defined(_WIN32)
#define CS_EXPORT __declspec(dllexport)
#else
#define CS_EXPORT __attribute__((visibility("default")))
#endif

typedef unsigned __int128 u128;

static inline int32_t pow5bits(int32_t e) { return (int32_t)(((uint32_t)e * 1217359u) >> 19) + 1; }
static inline int32_t log10_pow2(int32_t e) { return (int32_t)(((uint32_t)e * 78913u) >> 18); }
static inline int32_t log10_pow5(int32_t e) { return (int32_t)(((uint32_t)e * 732923u) >> 20); }

static inline int pow5_factor(uint64_t v)
{
    int count = 0;
    while (v % 5 == 0) {
        v /= 5;
        count++;
    }
    return count;
}

static inline int multiple_of_pow5(uint64_t v, int32_t p) { return pow5_factor(v) >= p; }
static inline int multiple_of_pow2(uint64_t v, int32_t p) { return (v & ((1ull << p) - 1)) == 0; }

/* (m * mul) >> j for the 128-bit multiplier mul (low, high) and j >= 64 */
static inline uint64_t mul_shift(uint64_t m, const uint64_t *mul, int32_t j)
{
    const u128 b0 = (u128)m * mul[0];
    const u128 b2 = (u128)m * mul[1];
    return (uint64_t)(((b0 >> 64) + b2) >> (j - 64));
}

/* The shortest digits of a finite positive double (bits without the sign): *exponent such that
   value = digits * 10^exponent. */
static uint64_t shortest_digits(uint64_t bits, int32_t *exponent)
{
    const uint64_t ieee_mantissa = bits & ((1ull << 52) - 1);
    const int32_t ieee_exponent = (int32_t)(bits >> 52);
    int32_t e2;
    uint64_t m2;
    if (ieee_exponent == 0) {
        e2 = 1 - 1023 - 52 - 2;
        m2 = ieee_mantissa;
    } else {
        e2 = ieee_exponent - 1023 - 52 - 2;
        m2 = (1ull << 52) | ieee_mantissa;
    }
    const int accept_bounds = (m2 & 1) == 0;
    const uint64_t mv = 4 * m2;
    const uint32_t mm_shift = ieee_mantissa != 0 || ieee_exponent <= 1;
    uint64_t vr, vp, vm;
    int32_t e10;
    int vm_trailing_zeros = 0, vr_trailing_zeros = 0;
    if (e2 >= 0) {
        const int32_t q = log10_pow2(e2) - (e2 > 3);
        e10 = q;
        const int32_t k = CS_POW5_INV_BITCOUNT + pow5bits(q) - 1;
        const int32_t i = -e2 + q + k;
        vr = mul_shift(4 * m2, CS_POW5_INV_SPLIT[q], i);
        vp = mul_shift(4 * m2 + 2, CS_POW5_INV_SPLIT[q], i);
        vm = mul_shift(4 * m2 - 1 - mm_shift, CS_POW5_INV_SPLIT[q], i);
        if (q <= 21) {
            if (mv % 5 == 0)
                vr_trailing_zeros = multiple_of_pow5(mv, q);
            else if (accept_bounds)
                vm_trailing_zeros = multiple_of_pow5(mv - 1 - mm_shift, q);
            else
                vp -= multiple_of_pow5(mv + 2, q);
        }
    } else {
        const int32_t q = log10_pow5(-e2) - (-e2 > 1);
        e10 = q + e2;
        const int32_t i = -e2 - q;
        const int32_t k = pow5bits(i) - CS_POW5_BITCOUNT;
        const int32_t j = q - k;
        vr = mul_shift(4 * m2, CS_POW5_SPLIT[i], j);
        vp = mul_shift(4 * m2 + 2, CS_POW5_SPLIT[i], j);
        vm = mul_shift(4 * m2 - 1 - mm_shift, CS_POW5_SPLIT[i], j);
        if (q <= 1) {
            vr_trailing_zeros = 1;
            if (accept_bounds)
                vm_trailing_zeros = mm_shift == 1;
            else
                --vp;
        } else if (q < 63) {
            vr_trailing_zeros = multiple_of_pow2(mv, q);
        }
    }
    int32_t removed = 0;
    uint8_t last_removed = 0;
    uint64_t output;
    if (vm_trailing_zeros || vr_trailing_zeros) {
        for (;;) {
            const uint64_t vp10 = vp / 10, vm10 = vm / 10;
            if (vp10 <= vm10) break;
            const uint32_t vm_digit = (uint32_t)(vm - 10 * vm10);
            const uint64_t vr10 = vr / 10;
            const uint32_t vr_digit = (uint32_t)(vr - 10 * vr10);
            vm_trailing_zeros &= vm_digit == 0;
            vr_trailing_zeros &= last_removed == 0;
            last_removed = (uint8_t)vr_digit;
            vr = vr10, vp = vp10, vm = vm10;
            ++removed;
        }
        if (vm_trailing_zeros) {
            for (;;) {
                const uint64_t vm10 = vm / 10;
                const uint32_t vm_digit = (uint32_t)(vm - 10 * vm10);
                if (vm_digit != 0) break;
                const uint64_t vp10 = vp / 10, vr10 = vr / 10;
                const uint32_t vr_digit = (uint32_t)(vr - 10 * vr10);
                vr_trailing_zeros &= last_removed == 0;
                last_removed = (uint8_t)vr_digit;
                vr = vr10, vp = vp10, vm = vm10;
                ++removed;
            }
        }
        if (vr_trailing_zeros && last_removed == 5 && vr % 2 == 0) last_removed = 4;  /* a tie: round to even */
        output = vr + ((vr == vm && (!accept_bounds || !vm_trailing_zeros)) || last_removed >= 5);
    } else {
        int round_up = 0;
        const uint64_t vp100 = vp / 100, vm100 = vm / 100;
        if (vp100 > vm100) {
            const uint64_t vr100 = vr / 100;
            round_up = vr - 100 * vr100 >= 50;
            vr = vr100, vp = vp100, vm = vm100;
            removed += 2;
        }
        for (;;) {
            const uint64_t vp10 = vp / 10, vm10 = vm / 10;
            if (vp10 <= vm10) break;
            const uint64_t vr10 = vr / 10;
            round_up = vr - 10 * vr10 >= 5;
            vr = vr10, vp = vp10, vm = vm10;
            ++removed;
        }
        output = vr + (vr == vm || round_up);
    }
    *exponent = e10 + removed;
    return output;
}

/* two decimal digits of 0 ... 99 */
static const char DIGIT_PAIRS[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/* n <= 17 digits from d to o, as one fixed-size copy (no call to memcpy for a variable size): both
   buffers have room for 17 bytes beyond what they hold */
static inline char *put_digits(char *o, const char *d, int n)
{
    memcpy(o, d, 17);
    return o + n;
}

/* x as Python's repr writes it, into out (at least NUMBER_BYTES + 17 bytes of room); returns the length */
static int format_double(double x, char *out)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    char *o = out;
    if (bits >> 63) *o++ = '-';
    bits &= ~(1ull << 63);
    if ((bits >> 52) == 0x7ff) {
        if (bits & ((1ull << 52) - 1)) {
            memcpy(out, "nan", 3);  /* repr drops the sign of a NaN */
            return 3;
        }
        memcpy(o, "inf", 3);
        return (int)(o - out) + 3;
    }
    if (bits == 0) {
        memcpy(o, "0.0", 3);
        return (int)(o - out) + 3;
    }
    int32_t exponent;
    uint64_t digits = shortest_digits(bits, &exponent);
    char text[40];
    char *t = text + 20;  /* the digits end here; 17 bytes of room after any of them */
    int n = 0;
    while (digits >= 100) {
        const uint64_t q = digits / 100;
        const unsigned pair = (unsigned)(digits - 100 * q);
        t -= 2, n += 2;
        memcpy(t, DIGIT_PAIRS + 2 * pair, 2);
        digits = q;
    }
    if (digits >= 10) {
        t -= 2, n += 2;
        memcpy(t, DIGIT_PAIRS + 2 * digits, 2);
    } else {
        *--t = (char)('0' + digits), n++;
    }
    const char *d = t;
    const int decpt = n + exponent;  /* value = 0.d1d2...dn * 10^decpt */
    if (decpt > -4 && decpt <= 16) {
        if (decpt <= 0) {
            *o++ = '0', *o++ = '.';
            for (int i = 0; i < -decpt; i++) *o++ = '0';
            o = put_digits(o, d, n);
        } else if (decpt >= n) {
            o = put_digits(o, d, n);
            for (int i = n; i < decpt; i++) *o++ = '0';
            *o++ = '.', *o++ = '0';
        } else {
            o = put_digits(o, d, decpt);
            *o++ = '.';
            o = put_digits(o, d + decpt, n - decpt);
        }
    } else {
        *o++ = d[0];
        if (n > 1) {
            *o++ = '.';
            o = put_digits(o, d + 1, n - 1);
        }
        int e = decpt - 1;
        *o++ = 'e';
        *o++ = e < 0 ? '-' : '+';
        if (e < 0) e = -e;
        if (e >= 100) *o++ = (char)('0' + e / 100);
        *o++ = (char)('0' + e / 10 % 10);
        *o++ = (char)('0' + e % 10);
    }
    return (int)(o - out);
}

/* Rows of a CSV: time, then the n_columns values of each row (row-major), separated by commas and ended by
   newlines, into out (room for 25 bytes a number and 17 more at its end).  Returns the bytes written. */
CS_EXPORT int64_t cs_format_rows(const double *times, const double *rows, int64_t n_rows, int64_t n_columns, char *out)
{
    char *o = out;
    for (int64_t i = 0; i < n_rows; i++) {
        o += format_double(times[i], o);
        const double *row = rows + i * n_columns;
        for (int64_t j = 0; j < n_columns; j++) {
            *o++ = ',';
            o += format_double(row[j], o);
        }
        *o++ = '\n';
    }
    return (int64_t)(o - out);
}

/* the formatting of one number (for the tests against repr) */
CS_EXPORT int cs_format_double(double x, char *out) { return format_double(x, out); }
