/* real.cl — the kernels' scalar type and the small exact-arithmetic helpers intersections use.
 * `real` is float; -DSN_DOUBLE makes it double (the reference precision) with no other change. */
#ifdef SN_DOUBLE
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double real;
typedef double3 real3;
typedef double4 real4;
#define SN_EPS DBL_EPSILON
#define SN_REAL_MAX DBL_MAX
#define convert_real3 convert_double3
#define convert_real4 convert_double4
#else
typedef float real;
typedef float3 real3;
typedef float4 real4;
#define SN_EPS FLT_EPSILON
#define SN_REAL_MAX FLT_MAX
#define convert_real3 convert_float3
#define convert_real4 convert_float4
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

/* Offsets of spawned rays, in units of eps times the magnitudes that bound a hit point's rounding
 * error (see each primitive's *_surface). 32 ulps covers the few roundings in p = o + t d plus the
 * error of t; measured re-intersection counts are in the tests. */
#define SN_OFFSET_ULPS R(32.0)

inline real3 load3(__global const real *p) { return (real3)(p[0], p[1], p[2]); }

inline real max_abs3(real3 v) { return fmax(fabs(v.x), fmax(fabs(v.y), fabs(v.z))); }

inline real max3(real3 v) { return fmax(v.x, fmax(v.y, v.z)); }

/* Knuth's TwoSum: s + e == a + b exactly. */
inline real two_sum(real a, real b, real *e)
{
    real s = a + b;
    real bb = s - a;
    *e = (a - (s - bb)) + (b - bb);
    return s;
}

/* Componentwise TwoSum for a - b: returns hi, writes the exact rounding error to *lo. */
inline real3 two_diff3(real3 a, real3 b, real3 *lo)
{
    real3 s = a - b;
    real3 bb = s - a;
    *lo = (a - (s - bb)) + (-b - bb);
    return s;
}

/* |h + l|^2 - r^2 with h, l a float-float vector: exact products by fma and an error-free
 * summation, so that the cancellation between |f|^2 and r^2 (a ray origin near a sphere of radius
 * 1e5, say) keeps its precision. The l.l term is below the result's rounding and is dropped. */
inline real norm2_minus_sq(real3 h, real3 l, real r)
{
    real px = h.x * h.x, py = h.y * h.y, pz = h.z * h.z, pr = r * r;
    real ex = fma(h.x, h.x, -px), ey = fma(h.y, h.y, -py), ez = fma(h.z, h.z, -pz);
    real er = fma(r, r, -pr);
    real e1, e2, e3;
    real s = two_sum(px, py, &e1);
    s = two_sum(s, pz, &e2);
    s = two_sum(s, -pr, &e3);
    return s + (((e1 + e2) + (e3 + ex)) + ((ey + ez) - er) + R(2.0) * dot(h, l));
}

/* a*b - c*d to within 1.5 ulp (Kahan; pbrt-v4 DifferenceOfProducts). */
inline real diff_of_products(real a, real b, real c, real d)
{
    real cd = c * d;
    real err = fma(-c, d, cd);
    real dop = fma(a, b, -cd);
    return dop + err;
}

inline real3 cross_accurate(real3 a, real3 b)
{
    return (real3)(diff_of_products(a.y, b.z, a.z, b.y), diff_of_products(a.z, b.x, a.x, b.z),
                   diff_of_products(a.x, b.y, a.y, b.x));
}
