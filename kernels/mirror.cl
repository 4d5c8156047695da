/* mirror.cl — perfect specular reflection: r = d - 2(d.n)n (the seed's "subtract the parallel
 * component twice"), throughput times the mirror's color. Two-sided. */
#ifdef SN_HAS_MIRROR
inline real3 mirror_reflect(real3 d, real3 n)
{
    return normalize(d - (R(2.0) * dot(d, n)) * n);
}
#endif
