/* rng.cl — counter-based random numbers: a pure function of (seed, pixel, sample, dimension), so
 * an image is a deterministic function of (scene, seed, spp) whatever the samples per launch, and
 * disjoint sample ranges (other launches, other ranks) draw independent streams.
 * Hash: pcg4d, Jarzynski & Olano, "Hash Functions for GPU Rendering", JCGT 9(3), 2020. */

inline uint4 pcg4d(uint4 v)
{
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    v ^= v >> 16u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    return v;
}

typedef struct { uint pixel, sample, seed; } RngKey;

/* Four uniforms in [0,1) for dimension `dim`. 24-bit values: exact in float, and the same numbers
 * in a double build, so float and double renders follow the same paths. */
inline real4 rng4(RngKey k, uint dim)
{
    uint4 h = pcg4d((uint4)(k.pixel, k.sample, k.seed, dim));
    return convert_real4(h >> 8u) * R(0x1.0p-24);
}
