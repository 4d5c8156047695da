/* intersect_ref.h — independent double-precision ray/primitive intersection, the yardstick the
 * float32 kernels are checked against. Written from the geometry (rays transformed into the
 * primitive's axis frame, as in the seed document), not translated from the kernels. */
#ifndef SNELL_INTERSECT_REF_H
#define SNELL_INTERSECT_REF_H

#include "ref_vec.h" /* RefVec3 */

typedef struct {
    int hit;       /* 1 if a hit with t > tmin was found */
    double t;      /* ray parameter of the nearest hit (direction need not be unit) */
    RefVec3 n;     /* unit geometric outward normal at the hit */
    int part;      /* 0 trunk/surface, 1 cap at 'from', 2 cap at 'to' */
} RefHit;

/* Each returns the nearest hit with t > tmin (use tmin = 0 for "positive t"). On a miss: hit = 0,
 * t = +INFINITY, n = (0,0,0), part = -1. */
RefHit ref_sphere(RefVec3 o, RefVec3 d, double tmin, RefVec3 center, double radius);
RefHit ref_plane(RefVec3 o, RefVec3 d, double tmin, RefVec3 point, RefVec3 normal);
RefHit ref_cylinder(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to, double radius);
RefHit ref_frustum(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to, double r_from, double r_to);

/* Distance (in units of the primitive's size) from the hit or near-miss of the ray to the nearest
 * silhouette or rim edge, for classifying hit/miss disagreements. Precisely: the smallest distance
 * by which the ray must be translated perpendicular to d for its hit/miss status (t > 0) to
 * change, divided by r (sphere) or max(r_from, r_to, |to - from|); +INFINITY when no such
 * translation exists (the primitive lies wholly at or behind the origin's perpendicular plane). */
double ref_edge_distance_cylinder(RefVec3 o, RefVec3 d, RefVec3 from, RefVec3 to, double radius);
double ref_edge_distance_frustum(RefVec3 o, RefVec3 d, RefVec3 from, RefVec3 to, double r_from, double r_to);
double ref_edge_distance_sphere(RefVec3 o, RefVec3 d, RefVec3 center, double radius);

/* Distance (same units) from the nearest hit with t > tmin to the nearer rim circle (or cone
 * apex), for classifying cap-versus-trunk (part/normal) disagreements, which happen on rims that
 * lie inside the silhouette; +INFINITY on a miss. */
double ref_rim_distance_cylinder(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to, double radius);
double ref_rim_distance_frustum(RefVec3 o, RefVec3 d, double tmin, RefVec3 from, RefVec3 to, double r_from, double r_to);

#endif
