/* cylinder.cl — capped cylinders (capped.cl with slope 0). Record: layout.h SN_CAPPED_*, SN_CYLINDER_*. */
#ifdef SN_HAS_CYLINDER

/* From the record's fields, each a lane (the same or each lane's own). */
inline Capped cylinder_from(const lreal *f)
{
    Capped s;
    s.m = vload_l(f + SN_CAPPED_CENTER);
    s.hh = f[SN_CAPPED_HALF_HEIGHT];
    s.w = vload_l(f + SN_CAPPED_AXIS);
    s.rm = s.ra = s.rb = f[SN_CYLINDER_RADIUS];
    s.k = R(0.0);
    s.bound = sqrt(s.hh * s.hh + s.rm * s.rm) * R(1.001);
    return s;
}

SN_CAPPED_KIND(cylinder, SN_CYLINDER_STRIDE, SN_PRIM_CYLINDER) /* cylinder_nearest, _load, _surface */
#endif
