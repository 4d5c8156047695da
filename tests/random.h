/* random.h — the tests' deterministic random numbers (each test keeps its own state and seed). */
#ifndef SNELL_TEST_RANDOM_H
#define SNELL_TEST_RANDOM_H

#include <stdint.h>

/* splitmix64 -> [0, 1) */
static inline double th_splitmix(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1p-53;
}

/* xorshift64: the next state */
static inline uint64_t th_xorshift(uint64_t *state)
{
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    return *state;
}

#endif
