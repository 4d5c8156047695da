/* mirror.cl — perfect specular reflection: r = d - 2(d.n)n (the seed's "subtract the parallel
 * component twice"), throughput times the mirror's color. Two-sided. */
#ifdef SN_HAS_MIRROR
inline vec3 mirror_reflect(vec3 d, vec3 n)
{
    return vnormalize(vsub(d, vscale(R(2.0) * vdot(d, n), n)));
}
#endif
