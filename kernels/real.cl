/* real.cl — the kernels' number types and the exact-arithmetic helpers intersections use.
 * `real` is float; -DSN_DOUBLE makes it double (the reference precision) with no other change.
 *
 * Every value that differs between paths is a lane type: one work-item traces a packet of SN_LANES
 * paths (16 float lanes or 8 double lanes on a CPU, where the lanes are one AVX-512 register; 1 on a
 * GPU, whose hardware already runs work-items in SIMD), and `lreal` is `real` widened to SN_LANES.
 * Everything from here to render.cl is written once over the lane types: with SN_LANES 1 they are
 * the scalar types and the same source is the scalar kernel. Divergence is by masks: a comparison of
 * lanes gives an `lmask`, LSEL picks per lane, LANY says whether any lane needs a branch at all.
 * Each lane does exactly the operations the scalar kernel does for its path (same expressions, so
 * the compiler contracts the same products into fma), so an image does not depend on SN_LANES. */
/* Every helper function, from here to the kernels in render.cl, is inlined: a call left in the
 * bounce loop would pass lane structs through memory. */
#pragma clang attribute push(__attribute__((always_inline)), apply_to = function)

#ifndef SN_LANES
#define SN_LANES 1
#endif

#ifdef SN_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
#define SN_REAL_T double
#define SN_MASK_T long /* a comparison of double lanes gives long lanes */
#define SN_EPS DBL_EPSILON
#define SN_REAL_MAX DBL_MAX
#else
typedef float real;
#define SN_REAL_T float
#define SN_MASK_T int
#define SN_EPS FLT_EPSILON
#define SN_REAL_MAX FLT_MAX
#endif

/* Literals: R(1.0) is a float literal in the float build (no double arithmetic, which devices
 * without fp64 reject) and a double literal in the double build. Pass literals only. */
#ifdef SN_DOUBLE
#define R(x) x
#else
#define R(x) x##f
#endif
#define SN_PI R(3.14159265358979323846)
#define SN_TWO_PI R(6.28318530717958647692)
#define SN_INV_PI R(0.318309886183790671538) /* a product, not a division (see vnormalize) */

/* Lane types: lreal (a real a lane), lmask (a comparison of lreals: scalar comparisons give 1 and
 * vector ones -1, and LSEL/USEL/LANY read either), luint and lint (indices and their comparisons).
 * USEL takes either mask, an lmask or an lint: M2I converts the one (in the double build a long
 * vector) and leaves the other as it is. */
#define SN_PASTE2(a, b) a##b
#define SN_PASTE(a, b) SN_PASTE2(a, b)
#if SN_LANES == 1
typedef real lreal;
typedef uint luint;
typedef int lint;
typedef int lmask;
#define LSEL(a, b, m) ((m) ? (real)(b) : (real)(a))
#define USEL(a, b, m) ((m) ? (uint)(b) : (uint)(a))
#define LANY(m) (m)
#define UMASK(b) (b) /* a condition the same in every lane, as a mask */
#define M2I(m) (m) /* lmask to lint */
#define I2M(m) (m) /* lint to lmask */
#define TO_LREAL(u) ((real)(u))
#define TO_LINT(x) ((int)(x))
#define LANE_ID 0u
#else
typedef SN_PASTE(SN_REAL_T, SN_LANES) lreal;
typedef SN_PASTE(uint, SN_LANES) luint;
typedef SN_PASTE(int, SN_LANES) lint;
typedef SN_PASTE(SN_MASK_T, SN_LANES) lmask;
#define LSEL(a, b, m) select((lreal)(a), (lreal)(b), (m))
#define USEL(a, b, m) select((luint)(a), (luint)(b), M2I(m))
#define LANY(m) lany(m)
#define UMASK(b) ((lmask)((b) ? -1 : 0))
#ifdef SN_DOUBLE
#define M2I(m) SN_PASTE(convert_int, SN_LANES)(m)
#define I2M(m) SN_PASTE(convert_long, SN_LANES)(m)
#else
#define M2I(m) (m)
#define I2M(m) (m)
#endif
#define TO_LREAL(u) SN_PASTE(SN_PASTE(convert_, SN_REAL_T), SN_LANES)(u)
#define TO_LINT(x) SN_PASTE(convert_int, SN_LANES)(x)
#define LVSTORE SN_PASTE(vstore, SN_LANES)
#define LVLOAD SN_PASTE(vload, SN_LANES)
#if SN_LANES == 4
#define LANE_ID ((luint)(0, 1, 2, 3))
#elif SN_LANES == 8
#define LANE_ID ((luint)(0, 1, 2, 3, 4, 5, 6, 7))
#elif SN_LANES == 16
#define LANE_ID ((luint)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15))
#else
#error "SN_LANES must be 1, 4, 8 or 16"
#endif
#endif

#if SN_LANES > 1
/* Whether any lane of a mask is set: the sign bits OR-folded to one lane, with no branch (the
 * built-in any() tested the halves one after another with a branch each). */
#define SN_FOLD2(v) ((v).x | (v).y)
#if SN_LANES == 16
#define SN_FOLD(v) SN_FOLD8((v).lo | (v).hi)
#define SN_FOLD8(v) SN_FOLD4((v).lo | (v).hi)
#define SN_FOLD4(v) SN_FOLD2((v).lo | (v).hi)
#elif SN_LANES == 8
#define SN_FOLD(v) SN_FOLD4((v).lo | (v).hi)
#define SN_FOLD4(v) SN_FOLD2((v).lo | (v).hi)
#else
#define SN_FOLD(v) SN_FOLD2((v).lo | (v).hi)
#endif
inline int __attribute__((overloadable)) lany(lmask m) { return SN_FOLD(m) < 0; }
#ifdef SN_DOUBLE
inline int __attribute__((overloadable)) lany(lint m) { return SN_FOLD(m) < 0; }
#endif
#endif

/* X once a lane with the lane's component selector (.s0, .s1, ...; nothing with one lane), as
 * statements (SN_FOR_LANES) or as a comma-separated list (SN_LANE_LIST). */
#if SN_LANES == 1
#define SN_FOR_LANES(X) X()
#define SN_LANE_LIST(X) X()
#elif SN_LANES == 4
#define SN_FOR_LANES(X) X(.s0) X(.s1) X(.s2) X(.s3)
#define SN_LANE_LIST(X) X(.s0), X(.s1), X(.s2), X(.s3)
#elif SN_LANES == 8
#define SN_FOR_LANES(X) X(.s0) X(.s1) X(.s2) X(.s3) X(.s4) X(.s5) X(.s6) X(.s7)
#define SN_LANE_LIST(X) X(.s0), X(.s1), X(.s2), X(.s3), X(.s4), X(.s5), X(.s6), X(.s7)
#else
#define SN_FOR_LANES(X)                                                                                  \
    X(.s0) X(.s1) X(.s2) X(.s3) X(.s4) X(.s5) X(.s6) X(.s7) X(.s8) X(.s9) X(.sa) X(.sb) X(.sc) X(.sd)     \
    X(.se) X(.sf)
#define SN_LANE_LIST(X)                                                                                  \
    X(.s0), X(.s1), X(.s2), X(.s3), X(.s4), X(.s5), X(.s6), X(.s7), X(.s8), X(.s9), X(.sa), X(.sb),      \
    X(.sc), X(.sd), X(.se), X(.sf)
#endif

/* Loads that differ per lane (the winner's primitive, a lane's material): p[i] for each lane's i,
 * built straight from scalar loads (a private array stored as vectors and read back element by
 * element stalled on store forwarding: 38% of the kernel's time). A lane that needs nothing must
 * still hold a valid index. */
#define SN_LOAD_LANE(S) p[i S]
inline lreal gather_real(__global const real *p, luint i) { return (lreal)(SN_LANE_LIST(SN_LOAD_LANE)); }
inline luint gather_uint(__global const uint *p, luint i) { return (luint)(SN_LANE_LIST(SN_LOAD_LANE)); }
#if SN_LANES == 1
inline lreal gather_float(__global const float *p, luint i) { return (real)p[i]; }
#else
inline lreal gather_float(__global const float *p, luint i)
{
    return TO_LREAL((SN_PASTE(float, SN_LANES))(SN_LANE_LIST(SN_LOAD_LANE)));
}
#endif
#undef SN_LOAD_LANE
/* p[i] = v in each lane of m (lanes write distinct i) */
#define SN_STORE_LANE(S) if (m S) p[i S] = v S;
inline void scatter_real(__global real *p, luint i, lreal v, lint m) { SN_FOR_LANES(SN_STORE_LANE) }
#undef SN_STORE_LANE
/* The sum of a uint's lanes. */
inline uint lsum_u(luint v)
{
#if SN_LANES == 1
    return v;
#else
#if SN_LANES == 16
    uint8 a = v.lo + v.hi;
    uint4 b = a.lo + a.hi;
#elif SN_LANES == 8
    uint4 b = v.lo + v.hi;
#else
    uint4 b = v;
#endif
    uint2 c = b.lo + b.hi;
    return c.x + c.y;
#endif
}

/* Small tables the same for every lane (a scene's primitives, materials, lights) are read at each
 * lane's entry by compares and blends over the entries, with loads the same in every lane: up to
 * SN_TABLE_BLEND_MAX entries that costs less than a gather's scalar loads and inserts per lane.
 * Fields [0, nf) of each lane's record i (< n) of a table of records `stride` apart: */
#define SN_TABLE_BLEND_MAX 16
inline void table_real(__global const real *g, uint stride, uint n, luint i, lreal *f, uint nf)
{
#if SN_LANES == 1
    (void)n;
    for (uint j = 0; j < nf; ++j) f[j] = g[i * stride + j];
#else
    if (n <= SN_TABLE_BLEND_MAX) {
        for (uint j = 0; j < nf; ++j) f[j] = (lreal)g[j];
        for (uint k = 1; k < n; ++k) {
            lmask is = I2M(i == k);
            for (uint j = 0; j < nf; ++j) f[j] = LSEL(f[j], g[k * stride + j], is);
        }
    } else {
        for (uint j = 0; j < nf; ++j) f[j] = gather_real(g, i * stride + j);
    }
#endif
}
/* the same for a table of floats (materials, light probabilities) */
inline void table_float(__global const float *g, uint stride, uint n, luint i, lreal *f, uint nf)
{
#if SN_LANES == 1
    (void)n;
    for (uint j = 0; j < nf; ++j) f[j] = (real)g[i * stride + j];
#else
    if (n <= SN_TABLE_BLEND_MAX) {
        for (uint j = 0; j < nf; ++j) f[j] = (lreal)(real)g[j];
        for (uint k = 1; k < n; ++k) {
            lmask is = I2M(i == k);
            for (uint j = 0; j < nf; ++j) f[j] = LSEL(f[j], (real)g[k * stride + j], is);
        }
    } else {
        for (uint j = 0; j < nf; ++j) f[j] = gather_float(g, i * stride + j);
    }
#endif
}
/* one uint of each lane's record i */
inline luint table_uint(__global const uint *g, uint stride, uint n, luint i)
{
#if SN_LANES == 1
    (void)n;
    return g[i * stride];
#else
    if (n > SN_TABLE_BLEND_MAX) return gather_uint(g, i * stride);
    luint v = g[0];
    for (uint k = 1; k < n; ++k) v = USEL(v, g[k * stride], i == k);
    return v;
#endif
}

/* 1 in each lane of m, else 0: per-lane counters */
#define LCOUNT(m) USEL(0u, 1u, m)

/* Offsets of spawned rays, in units of eps times the magnitudes that bound a hit point's rounding
 * error (see each primitive's *_surface). 32 ulps covers the few roundings in p = o + t d plus the
 * error of t; measured re-intersection counts are in the tests. */
#define SN_OFFSET_ULPS R(32.0)

/* Knuth's TwoSum: s + e == a + b exactly. */
inline lreal two_sum(lreal a, lreal b, lreal *e)
{
    lreal s = a + b;
    lreal bb = s - a;
    *e = (a - (s - bb)) + (b - bb);
    return s;
}

/* a*b - c*d to within 1.5 ulp (Kahan; pbrt-v4 DifferenceOfProducts). */
inline lreal diff_of_products(lreal a, lreal b, lreal c, lreal d)
{
    lreal cd = c * d;
    lreal err = fma(-c, d, cd);
    lreal dop = fma(a, b, -cd);
    return dop + err;
}

/* vec3: three lanes of reals, the one vector type of the kernels (a point or direction per path). */
typedef struct {
    lreal x, y, z;
} vec3;

inline vec3 v3(lreal x, lreal y, lreal z) { vec3 v = {x, y, z}; return v; }
inline vec3 v3s(lreal s) { return v3(s, s, s); }
inline vec3 vadd(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
inline vec3 vsub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
inline vec3 vmul(vec3 a, vec3 b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
inline vec3 vscale(lreal s, vec3 a) { return v3(s * a.x, s * a.y, s * a.z); }
inline vec3 vneg(vec3 a) { return v3(-a.x, -a.y, -a.z); }
/* a + s b (contracted into fma) */
inline vec3 vmad(vec3 a, lreal s, vec3 b) { return v3(a.x + s * b.x, a.y + s * b.y, a.z + s * b.z); }
inline lreal vdot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline vec3 vcross(vec3 a, vec3 b)
{
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
inline lreal vlength(vec3 a) { return sqrt(vdot(a, a)); }
/* One division and three products, not three divisions: the divider is the kernel's scarcest unit
 * (a 16-lane division occupies it ~10 cycles); the result is within an ulp more of unit length. */
inline vec3 vnormalize(vec3 a)
{
    lreal inv = R(1.0) / vlength(a);
    return v3(a.x * inv, a.y * inv, a.z * inv);
}
inline lreal vmax_abs(vec3 v) { return fmax(fabs(v.x), fmax(fabs(v.y), fabs(v.z))); }
inline lreal vmax(vec3 v) { return fmax(v.x, fmax(v.y, v.z)); }
/* a where m is false, b where it is true, per lane */
inline vec3 vsel(vec3 a, vec3 b, lmask m) { return v3(LSEL(a.x, b.x, m), LSEL(a.y, b.y, m), LSEL(a.z, b.z, m)); }
/* p[0..2], the same in every lane (a primitive's field while every lane tests that primitive) */
inline vec3 vload_u(__global const real *p) { return v3((lreal)p[0], (lreal)p[1], (lreal)p[2]); }
/* f[0..2] of a record read into lanes (table_real), and the reverse */
inline vec3 vload_l(const lreal *f) { return v3(f[0], f[1], f[2]); }
inline void vstore_l(vec3 v, lreal *f) { f[0] = v.x; f[1] = v.y; f[2] = v.z; }
/* p[i..i+2] for each lane's i */
inline vec3 vgather(__global const real *p, luint i)
{
    return v3(gather_real(p, i), gather_real(p, i + 1u), gather_real(p, i + 2u));
}

/* Componentwise TwoSum for a - b: returns hi, writes the exact rounding error to *lo. */
inline vec3 vtwo_diff(vec3 a, vec3 b, vec3 *lo)
{
    lreal ex, ey, ez;
    vec3 s = v3(two_sum(a.x, -b.x, &ex), two_sum(a.y, -b.y, &ey), two_sum(a.z, -b.z, &ez));
    *lo = v3(ex, ey, ez);
    return s;
}

/* |h + l|^2 - r^2 with h, l a float-float vector: exact products by fma and an error-free
 * summation, so that the cancellation between |f|^2 and r^2 (a ray origin near a sphere of radius
 * 1e5, say) keeps its precision. The l.l term is below the result's rounding and is dropped. */
inline lreal vnorm2_minus_sq(vec3 h, vec3 l, lreal r)
{
    lreal px = h.x * h.x, py = h.y * h.y, pz = h.z * h.z, pr = r * r;
    lreal ex = fma(h.x, h.x, -px), ey = fma(h.y, h.y, -py), ez = fma(h.z, h.z, -pz);
    lreal er = fma(r, r, -pr);
    lreal e1, e2, e3;
    lreal s = two_sum(px, py, &e1);
    s = two_sum(s, pz, &e2);
    s = two_sum(s, -pr, &e3);
    return s + (((e1 + e2) + (e3 + ex)) + ((ey + ez) - er) + R(2.0) * vdot(h, l));
}

inline vec3 vcross_accurate(vec3 a, vec3 b)
{
    return v3(diff_of_products(a.y, b.z, a.z, b.y), diff_of_products(a.z, b.x, a.x, b.z),
              diff_of_products(a.x, b.y, a.y, b.x));
}

/* sin and cos of 2 pi u for u in [0, 1), without the library's sin/cos (whose argument reduction
 * and vector forms need not agree bit for bit with the scalar ones): 4u is exact for the 24-bit
 * uniforms, so the quadrant q = rint(4u) and f = 4u - q in [-1/2, 1/2] are exact, and Taylor
 * polynomials of t = f pi/2 in [-pi/4, pi/4] are within a few ulps (float: to t^9 and t^10,
 * truncation below 2e-9; double: to t^17 and t^18, below 1e-19). */
inline void sincos_turn(lreal u, lreal *s, lreal *c)
{
    lreal v = R(4.0) * u, q = rint(v), f = v - q;
    lreal t = f * R(1.57079632679489661923), t2 = t * t;
#ifdef SN_DOUBLE
    lreal sp = t + (t * t2) * (-1.0 / 6.0 + t2 * (1.0 / 120.0 + t2 * (-1.0 / 5040.0 + t2 * (1.0 / 362880.0
                + t2 * (-1.0 / 39916800.0 + t2 * (1.0 / 6227020800.0 + t2 * (-1.0 / 1307674368000.0
                + t2 * (1.0 / 355687428096000.0))))))));
    lreal cp = 1.0 + t2 * (-0.5 + t2 * (1.0 / 24.0 + t2 * (-1.0 / 720.0 + t2 * (1.0 / 40320.0
                + t2 * (-1.0 / 3628800.0 + t2 * (1.0 / 479001600.0 + t2 * (-1.0 / 87178291200.0
                + t2 * (1.0 / 20922789888000.0 + t2 * (-1.0 / 6402373705728000.0)))))))));
#else
    lreal sp = t + (t * t2) * (-1.0f / 6.0f + t2 * (1.0f / 120.0f + t2 * (-1.0f / 5040.0f + t2 * (1.0f / 362880.0f))));
    lreal cp = 1.0f + t2 * (-0.5f + t2 * (1.0f / 24.0f + t2 * (-1.0f / 720.0f + t2 * (1.0f / 40320.0f
                                                                                   + t2 * (-1.0f / 3628800.0f)))));
#endif
    lint k = TO_LINT(q) & 3;
    lmask k0 = I2M(k == 0), k1 = I2M(k == 1), k2 = I2M(k == 2);
    *s = LSEL(LSEL(LSEL(-cp, -sp, k2), cp, k1), sp, k0);
    *c = LSEL(LSEL(LSEL(sp, -cp, k2), -sp, k1), cp, k0);
}
