/* sampler.cl — the renderer's one source of random numbers: (pixel, sample index, dimension) ->
 * four uniforms in [0,1), selected at build time (the program compiles only the scene's sampler):
 *
 * independent (the default): rng.cl's pcg4d of (seed, pixel, sample, dimension), bit for bit.
 *
 * -DSN_SAMPLER_SOBOL: Owen-scrambled Sobol' (Burley, "Practical Hash-based Owen Scrambling", JCGT
 * 9(4), 2020; Blender Cycles' Sobol-Burley is the same construction): each dimension set (the
 * camera's, and per bounce the BSDF's and the light sample's) is a 4D Sobol' point whose index is
 * shuffled by a nested uniform scramble and whose four coordinates are each Owen-scrambled, every
 * scramble seeded by a hash of (seed, pixel, dimension set, replicate): the shuffle pads the sets
 * against each other, and each set's first 2^m points stay a (0,m,2)-net in its first two
 * coordinates and stratified in each one. The sample index s is the global one: replicate s & 1,
 * point s >> 1 of that replicate's sequence, so the even and the odd samples of a pixel are two
 * independent randomisations (the error estimate compares their means: host/estimate.c), a pixel's
 * samples are a prefix of each replicate's sequence (adaptive sampling) and disjoint sample ranges
 * add up (merge, MPI). Direction numbers: dimension 1 is van der Corput, 2-4 Joe & Kuo's
 * new-joe-kuo-6.21201 ("2 1 0 1", "3 2 1 1 3", "4 3 1 1 3 1"), generated, not typed (and checked
 * by tests/test_sampler.c), here bit-reversed so the scramble needs fewer reversals. */

#define SN_NEE_DIM 0x10000u /* dimensions of light samples: SN_NEE_DIM + depth */

#ifdef SN_SAMPLER_SOBOL

/* The bits of each lane in reverse order: within each byte, then the bytes (a byte swap, which the
 * compiler makes one shuffle; 1.37x -> 1.28x the independent render's time on SmallptGPU's planes
 * against a fifth swap stage). */
inline luint sn_reverse_bits(luint x)
{
    x = ((x >> 1u) & 0x55555555u) | ((x & 0x55555555u) << 1u);
    x = ((x >> 2u) & 0x33333333u) | ((x & 0x33333333u) << 2u);
    x = ((x >> 4u) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4u);
    return (x >> 24u) | ((x >> 8u) & 0xff00u) | ((x << 8u) & 0xff0000u) | (x << 24u);
}

/* Burley's Laine-Karras-style permutation: each bit flipped by a hash of the bits below it (a
 * nested uniform scramble of the bit-reversed value). */
inline luint sn_lk_permute(luint x, luint seed)
{
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

/* Sobol' dimensions 2-4 as W[d][k] = reverse(v_d[31 - k]): reverse(x_d) of index j is the XOR of
 * W[d][k] over the set bits k of reverse(j). */
__constant uint sn_sobol_w[3][32] = {
    {0xffffffffu, 0x55555555u, 0x33333333u, 0x11111111u, 0x0f0f0f0fu, 0x05050505u, 0x03030303u, 0x01010101u,
     0x00ff00ffu, 0x00550055u, 0x00330033u, 0x00110011u, 0x000f000fu, 0x00050005u, 0x00030003u, 0x00010001u,
     0x0000ffffu, 0x00005555u, 0x00003333u, 0x00001111u, 0x00000f0fu, 0x00000505u, 0x00000303u, 0x00000101u,
     0x000000ffu, 0x00000055u, 0x00000033u, 0x00000011u, 0x0000000fu, 0x00000005u, 0x00000003u, 0x00000001u},
    {0xaaaa00a3u, 0x77770071u, 0x3939003au, 0x16160017u, 0x09a30009u, 0x06710006u, 0x033a0003u, 0x01170001u,
     0x00a3aaaau, 0x00717777u, 0x003a3939u, 0x00171616u, 0x000909a3u, 0x00060671u, 0x0003033au, 0x00010117u,
     0x0000aa09u, 0x00007706u, 0x00003903u, 0x00001601u, 0x000009aau, 0x00000677u, 0x00000339u, 0x00000116u,
     0x000000a3u, 0x00000071u, 0x0000003au, 0x00000017u, 0x00000009u, 0x00000006u, 0x00000003u, 0x00000001u},
    {0xc900a00au, 0x45004004u, 0x2e003003u, 0x1f001001u, 0x0a000b6du, 0x0400079eu, 0x030002a7u, 0x0100011au,
     0x00b6dba4u, 0x0079e7dbu, 0x002a7289u, 0x0011a105u, 0x000c9baeu, 0x000457dfu, 0x0002e28au, 0x0001f104u,
     0x0000a0c3u, 0x00004041u, 0x0000302du, 0x0000101eu, 0x00000b67u, 0x0000079au, 0x000002a4u, 0x0000011bu,
     0x000000c9u, 0x00000045u, 0x0000002eu, 0x0000001fu, 0x0000000au, 0x00000004u, 0x00000003u, 0x00000001u}};

/* The four coordinates as 32-bit fractions of point `index` of the sequence seeded by h (its
 * shuffle) and s0..s3 (its coordinates' scrambles): Burley's shuffled_scrambled_sobol4d. */
inline void sn_sobol4_bits(luint index, luint h, luint s0, luint s1, luint s2, luint s3, luint out[4])
{
    luint r = sn_lk_permute(sn_reverse_bits(index), h); /* the shuffled index, bit-reversed */
    luint y1 = 0u, y2 = 0u, y3 = 0u;
    for (uint k = 0; k < 32u; ++k) {
        luint m = (luint)0u - ((r >> k) & 1u);
        y1 ^= m & sn_sobol_w[0][k];
        y2 ^= m & sn_sobol_w[1][k];
        y3 ^= m & sn_sobol_w[2][k];
    }
    out[0] = sn_reverse_bits(sn_lk_permute(sn_reverse_bits(r), s0));
    out[1] = sn_reverse_bits(sn_lk_permute(y1, s1));
    out[2] = sn_reverse_bits(sn_lk_permute(y2, s2));
    out[3] = sn_reverse_bits(sn_lk_permute(y3, s3));
}

/* Dimension set `dim` of each lane's sample: its seeds from pcg4d of (pixel, replicate, seed, set). */
inline Rand4 sobol4(RngKey k, luint dim)
{
    luint x = k.pixel, y = (k.sample & 1u) ^ 0x50b01u, z = (luint)k.seed, w = dim;
    pcg4d(&x, &y, &z, &w);
    luint h = (x ^ (w >> 15u)) * 0x2c1b3c6du;
    luint b[4];
    sn_sobol4_bits(k.sample >> 1u, h ^ (h >> 12u), x, y, z, w, b);
    return rand4_of_bits(b[0], b[1], b[2], b[3]);
}

/* Dimension set `dim`: the camera's (0) and each bounce's BSDF sample (1 + depth: x, y the
 * direction, z the roulette, w the dielectric's choice). */
inline Rand4 sample4(RngKey k, luint dim) { return sobol4(k, dim); }
/* The light sample at `depth`: nee.cl reads x as the light's pick, (y, z) as the point or
 * direction, w as the capped surfaces' part; the 2D net (coordinates 0, 1) goes to (y, z). */
inline Rand4 sample4_light(RngKey k, luint depth)
{
    Rand4 u = sobol4(k, SN_NEE_DIM + depth), r = {u.z, u.x, u.y, u.w};
    return r;
}

#else /* independent */

inline Rand4 sample4(RngKey k, luint dim) { return rng4(k, dim); }
inline Rand4 sample4_light(RngKey k, luint depth) { return rng4(k, SN_NEE_DIM + depth); }

#endif
