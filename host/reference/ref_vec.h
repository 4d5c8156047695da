/* ref_vec.h — double 3-vectors: the reference's arithmetic, and the tests' that check the kernels
 * and the reference (tests/test_intersect.c, test_reference.c, test_render.c). */
#ifndef SNELL_REF_VEC_H
#define SNELL_REF_VEC_H

#include <math.h>

typedef struct { double x, y, z; } RefVec3;

static inline RefVec3 vv(double x, double y, double z)
{
    RefVec3 v = {x, y, z};
    return v;
}
static inline RefVec3 add(RefVec3 a, RefVec3 b) { return vv(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline RefVec3 sub(RefVec3 a, RefVec3 b) { return vv(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline RefVec3 mul(RefVec3 a, double s) { return vv(a.x * s, a.y * s, a.z * s); }
static inline double dot(RefVec3 a, RefVec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline RefVec3 cross(RefVec3 a, RefVec3 b)
{
    return vv(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline double len(RefVec3 a) { return sqrt(dot(a, a)); }
static inline RefVec3 unit(RefVec3 a) { return mul(a, 1.0 / len(a)); }

#endif
