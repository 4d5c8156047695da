/* cylinder.cl — capped cylinders (capped.cl with slope 0). Record: layout.h SN_CAPPED_*, SN_CYLINDER_*. */
#ifdef SN_HAS_CYLINDER

/* From the record's fields, each a lane (the same or each lane's own). */
inline Capped cylinder_from(const lreal *f)
{
    lreal half_height = f[SN_CAPPED_HALF_HEIGHT], r = f[SN_CYLINDER_RADIUS];
    return capped_make(f, r, R(0.0), r, r, sqrt(half_height * half_height + r * r) * R(1.001));
}

SN_CAPPED_KIND(cylinder, SN_CYLINDER_STRIDE, SN_PRIM_CYLINDER) /* cylinder_nearest, _load, _surface */
#endif
