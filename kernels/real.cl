/* real.cl — the kernels' scalar type and the small exact-arithmetic helpers intersections use.
 * `real` is float; -DSN_DOUBLE makes it double (the reference precision) with no other change. */
/* Every helper function, from here to the kernels in render.cl, is inlined: a call left in the
 * bounce loop (the inliner declines the big ones) keeps PoCL from vectorising it (see vec3). */
#pragma clang attribute push(__attribute__((always_inline)), apply_to = function)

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

inline real max_abs3(real3 v) { return fmax(fabs(v.x), fmax(fabs(v.y), fabs(v.z))); }

/* Knuth's TwoSum: s + e == a + b exactly. */
inline real two_sum(real a, real b, real *e)
{
    real s = a + b;
    real bb = s - a;
    *e = (a - (s - bb)) + (b - bb);
    return s;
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

/* vec3: three scalars, the hot path's vector type. PoCL runs a work-group as a loop over its
 * work-items and vectorises that loop across SIMD lanes (one work-item a lane), but only when the
 * loop holds no instruction of an OpenCL vector type: real3 arithmetic keeps every work-item
 * scalar. Intersections, materials and the bounce loop use vec3; capped.cl keeps real3 (cylinders
 * and frustums convert at the call). */
typedef struct {
    real x, y, z;
    real pad_[2]; /* never used: over 16 bytes, so the x86-64 calling convention passes a vec3 in
                     memory, whose copies the optimiser splits into scalars; a 12-byte struct would
                     be passed packed as <2 x float> and float, vector values that stay behind */
} vec3;

inline vec3 v3(real x, real y, real z) { vec3 v = {x, y, z, {R(0.0), R(0.0)}}; return v; }
inline vec3 v3s(real s) { return v3(s, s, s); }
inline vec3 vadd(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
inline vec3 vsub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
inline vec3 vmul(vec3 a, vec3 b) { return v3(a.x * b.x, a.y * b.y, a.z * b.z); }
inline vec3 vscale(real s, vec3 a) { return v3(s * a.x, s * a.y, s * a.z); }
inline vec3 vneg(vec3 a) { return v3(-a.x, -a.y, -a.z); }
/* a + s b, as o + t * d is written for real3 (the same contraction into fma) */
inline vec3 vmad(vec3 a, real s, vec3 b) { return v3(a.x + s * b.x, a.y + s * b.y, a.z + s * b.z); }
inline real vdot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline vec3 vcross(vec3 a, vec3 b)
{
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
inline vec3 vnormalize(vec3 a)
{
    real l = sqrt(vdot(a, a));
    return v3(a.x / l, a.y / l, a.z / l);
}
inline real vmax_abs(vec3 v) { return fmax(fabs(v.x), fmax(fabs(v.y), fabs(v.z))); }
inline real vmax(vec3 v) { return fmax(v.x, fmax(v.y, v.z)); }
inline vec3 vload(__global const real *p) { return v3(p[0], p[1], p[2]); }
inline real3 to_real3(vec3 v) { return (real3)(v.x, v.y, v.z); }
inline vec3 from_real3(real3 v) { return v3(v.x, v.y, v.z); }

/* Componentwise TwoSum for a - b: returns hi, writes the exact rounding error to *lo. */
inline vec3 vtwo_diff(vec3 a, vec3 b, vec3 *lo)
{
    real ex, ey, ez;
    vec3 s = v3(two_sum(a.x, -b.x, &ex), two_sum(a.y, -b.y, &ey), two_sum(a.z, -b.z, &ez));
    *lo = v3(ex, ey, ez);
    return s;
}

/* |h + l|^2 - r^2 with h, l a float-float vector: exact products by fma and an error-free
 * summation, so that the cancellation between |f|^2 and r^2 (a ray origin near a sphere of radius
 * 1e5, say) keeps its precision. The l.l term is below the result's rounding and is dropped. */
inline real vnorm2_minus_sq(vec3 h, vec3 l, real r)
{
    real px = h.x * h.x, py = h.y * h.y, pz = h.z * h.z, pr = r * r;
    real ex = fma(h.x, h.x, -px), ey = fma(h.y, h.y, -py), ez = fma(h.z, h.z, -pz);
    real er = fma(r, r, -pr);
    real e1, e2, e3;
    real s = two_sum(px, py, &e1);
    s = two_sum(s, pz, &e2);
    s = two_sum(s, -pr, &e3);
    return s + (((e1 + e2) + (e3 + ex)) + ((ey + ez) - er) + R(2.0) * vdot(h, l));
}

inline vec3 vcross_accurate(vec3 a, vec3 b)
{
    return v3(diff_of_products(a.y, b.z, a.z, b.y), diff_of_products(a.z, b.x, a.x, b.z),
              diff_of_products(a.x, b.y, a.y, b.x));
}

/* sin and cos of 2 pi u for u in [0, 1). The float build avoids the library's sin/cos (their
 * argument reduction is an out-of-line call that stops vectorisation): 4u is exact for the 24-bit
 * uniforms, so the quadrant q = rint(4u) and f = 4u - q in [-1/2, 1/2] are exact, and the
 * polynomials of t = f pi/2 in [-pi/4, pi/4] (Taylor to t^9 and t^10, truncation below 2e-9) are
 * within a few ulps. The double build keeps the library's functions. */
inline void sincos_turn(real u, real *s, real *c)
{
#ifdef SN_DOUBLE
    real phi = SN_TWO_PI * u;
    *s = sin(phi);
    *c = cos(phi);
#else
    float v = 4.0f * u, q = rint(v), f = v - q;
    float t = f * 1.57079632679489661923f, t2 = t * t;
    float sp = t + (t * t2) * (-1.0f / 6.0f + t2 * (1.0f / 120.0f + t2 * (-1.0f / 5040.0f + t2 * (1.0f / 362880.0f))));
    float cp = 1.0f + t2 * (-0.5f + t2 * (1.0f / 24.0f + t2 * (-1.0f / 720.0f + t2 * (1.0f / 40320.0f
                                                                                   + t2 * (-1.0f / 3628800.0f)))));
    int k = (int)q & 3;
    *s = k == 0 ? sp : k == 1 ? cp : k == 2 ? -sp : -cp;
    *c = k == 0 ? cp : k == 1 ? -sp : k == 2 ? -cp : sp;
#endif
}
