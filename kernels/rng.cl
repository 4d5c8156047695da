/* rng.cl — counter-based random numbers: a pure function of (seed, pixel, sample, dimension), so
 * an image is a deterministic function of (scene, seed, spp) whatever the samples per launch, the
 * lane a path runs in, and the ranks, and disjoint sample ranges draw independent streams.
 * Hash: pcg4d, Jarzynski & Olano, "Hash Functions for GPU Rendering", JCGT 9(3), 2020, on four
 * uint lanes. */

typedef struct {
    luint pixel, sample; /* per lane */
    uint seed;
} RngKey;

typedef struct { lreal x, y, z, w; } Rand4;

/* pcg4d of (x, y, z, w), in place (the samplers' one hash). */
inline void pcg4d(luint *px, luint *py, luint *pz, luint *pw)
{
    luint x = *px * 1664525u + 1013904223u, y = *py * 1664525u + 1013904223u;
    luint z = *pz * 1664525u + 1013904223u, w = *pw * 1664525u + 1013904223u;
    x += y * w; y += z * x; z += x * y; w += y * z;
    x ^= x >> 16u; y ^= y >> 16u; z ^= z >> 16u; w ^= w >> 16u;
    x += y * w; y += z * x; z += x * y; w += y * z;
    *px = x;
    *py = y;
    *pz = z;
    *pw = w;
}

/* Four uniforms in [0,1) from the top 24 bits of four words: exact in float, and the same numbers
 * in a double build, so float and double renders follow the same paths. */
inline Rand4 rand4_of_bits(luint x, luint y, luint z, luint w)
{
    Rand4 r = {TO_LREAL(x >> 8u) * R(0x1.0p-24), TO_LREAL(y >> 8u) * R(0x1.0p-24), TO_LREAL(z >> 8u) * R(0x1.0p-24),
               TO_LREAL(w >> 8u) * R(0x1.0p-24)};
    return r;
}

/* Four uniforms in [0,1) for dimension `dim`. */
inline Rand4 rng4(RngKey k, luint dim)
{
    luint x = k.pixel, y = k.sample, z = (luint)k.seed, w = dim;
    pcg4d(&x, &y, &z, &w);
    return rand4_of_bits(x, y, z, w);
}
