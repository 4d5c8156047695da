/* frustum.cl — capped conical frustums and cones (capped.cl). Record: layout.h SN_CAPPED_*,
 * SN_FRUSTUM_*. */
#ifdef SN_HAS_FRUSTUM

/* From the record's fields, each a lane (the same or each lane's own). */
inline Capped frustum_from(const lreal *f)
{
    return capped_make(f, f[SN_FRUSTUM_MID_RADIUS], f[SN_FRUSTUM_SLOPE], f[SN_FRUSTUM_R_FROM], f[SN_FRUSTUM_R_TO],
                       f[SN_FRUSTUM_BOUND]);
}

SN_CAPPED_KIND(frustum, SN_FRUSTUM_STRIDE, SN_PRIM_FRUSTUM) /* frustum_nearest, _load, _surface */
#endif
