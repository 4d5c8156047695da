/* frustum.cl — capped conical frustums and cones (capped.cl). Record: layout.h SN_CAPPED_*,
 * SN_FRUSTUM_*. */
#ifdef SN_HAS_FRUSTUM

/* From the record's fields, each a lane (the same or each lane's own). */
inline Capped frustum_from(const lreal *f)
{
    Capped s;
    s.m = vload_l(f + SN_CAPPED_CENTER);
    s.hh = f[SN_CAPPED_HALF_HEIGHT];
    s.w = vload_l(f + SN_CAPPED_AXIS);
    s.rm = f[SN_FRUSTUM_MID_RADIUS];
    s.k = f[SN_FRUSTUM_SLOPE];
    s.ra = f[SN_FRUSTUM_R_FROM];
    s.rb = f[SN_FRUSTUM_R_TO];
    s.bound = f[SN_FRUSTUM_BOUND];
    return s;
}

SN_CAPPED_KIND(frustum, SN_FRUSTUM_STRIDE, SN_PRIM_FRUSTUM) /* frustum_nearest, _load, _surface */
#endif
