/* BLAKE2s (RFC 7693) for the Glory v2 receiver: the compression function (the MAC of
 * glory_rx2.c is one compression with the key block precomputed) and the general hash for the
 * self-tests against the RFC and BLAKE2 KAT vectors. C99, no allocation. */
#include "glory_rx2.h"

#include <string.h>

/* ------------------------------------------------------------------ BLAKE2s, RFC 7693 */

const GRX2_FLASH uint32_t GRX2_B2S_IV[8] = {0x6A09E667u, 0xBB67AE85u, 0x3C6EF372u, 0xA54FF53Au,
                                   0x510E527Fu, 0x9B05688Cu, 0x1F83D9ABu, 0x5BE0CD19u};
static const GRX2_FLASH uint8_t B2S_SIGMA[10][16] = {
    {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15},
    {14, 10, 4, 8, 9, 15, 13, 6, 1, 12, 0, 2, 11, 7, 5, 3},
    {11, 8, 12, 0, 5, 2, 15, 13, 10, 14, 3, 6, 7, 1, 9, 4},
    {7, 9, 3, 1, 13, 12, 11, 14, 2, 6, 5, 10, 4, 0, 15, 8},
    {9, 0, 5, 7, 2, 4, 10, 15, 14, 1, 11, 12, 6, 8, 3, 13},
    {2, 12, 6, 10, 0, 11, 8, 3, 4, 13, 7, 5, 15, 14, 1, 9},
    {12, 5, 1, 15, 14, 13, 4, 10, 0, 7, 6, 3, 9, 2, 8, 11},
    {13, 11, 7, 14, 12, 1, 3, 9, 5, 0, 15, 4, 8, 6, 2, 10},
    {6, 15, 14, 9, 11, 3, 0, 8, 12, 2, 13, 7, 1, 4, 10, 5},
    {10, 2, 8, 4, 7, 6, 1, 5, 15, 11, 9, 14, 3, 12, 13, 0}};

/* The rotations of G by constants, written so that an 8-bit compiler sees byte moves: 16 and 8
 * are pure byte rotations, 12 = 8 + 4, 7 = 8 - 1 (a rotation by a variable count would be a
 * loop of single-bit shifts on an AVR: 4x slower in all). */
#define ROTR8(x) (((x) >> 8) | ((x) << 24))
#define ROTR16(x) (((x) >> 16) | ((x) << 16))
#define ROTR4(x) (((x) >> 4) | ((x) << 28))
#define ROTL1(x) (((x) << 1) | ((x) >> 31))

static uint32_t load32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* G on local copies of its four words (an 8-bit compiler keeps them in registers). */
#define B2S_G(a, b, c, d, x, y)                                                                   \
    do {                                                                                      \
        uint32_t A = v[a], B = v[b], C = v[c], D = v[d];                                      \
        A = A + B + (x);                                                                      \
        D ^= A;                                                                               \
        D = ROTR16(D);                                                                        \
        C = C + D;                                                                            \
        B ^= C;                                                                               \
        B = ROTR8(B);                                                                         \
        B = ROTR4(B);                                                                         \
        A = A + B + (y);                                                                      \
        D ^= A;                                                                               \
        D = ROTR8(D);                                                                         \
        C = C + D;                                                                            \
        B ^= C;                                                                               \
        B = ROTL1(B);                                                                         \
        B = ROTR8(B);                                                                         \
        v[a] = A;                                                                             \
        v[b] = B;                                                                             \
        v[c] = C;                                                                             \
        v[d] = D;                                                                             \
    } while (0)

/* One compression of the 64-byte block `b` into h, with byte count t and the last flag. */
/* The message words are read from the block as they are used (no 64-byte copy). On the AVR
 * the working state is static (absolute addresses: an 8-bit core reaches a
 * 128-byte stack frame only through pointer arithmetic; 2x faster, 128 bytes off the stack);
 * not reentrant there, which the firmware (one caller, the main loop) never needs. */
#define M(i) load32(b + 4 * (i))
#ifdef __AVR__
#define B2S_STATE static
#else
#define B2S_STATE
#endif

void grx2_b2s_compress(uint32_t h[8], const uint8_t b[64], uint32_t t0, uint32_t t1, int last)
{
    B2S_STATE uint32_t v[16];
    for (int i = 0; i < 8; i++) {
        v[i] = h[i];
        v[i + 8] = GRX2_B2S_IV[i];
    }
    v[12] ^= t0;
    v[13] ^= t1;
    if (last)
        v[14] = ~v[14];
    for (int r = 0; r < 10; r++) {
        const GRX2_FLASH uint8_t *s = B2S_SIGMA[r];
        B2S_G(0, 4, 8, 12, M(s[0]), M(s[1]));
        B2S_G(1, 5, 9, 13, M(s[2]), M(s[3]));
        B2S_G(2, 6, 10, 14, M(s[4]), M(s[5]));
        B2S_G(3, 7, 11, 15, M(s[6]), M(s[7]));
        B2S_G(0, 5, 10, 15, M(s[8]), M(s[9]));
        B2S_G(1, 6, 11, 12, M(s[10]), M(s[11]));
        B2S_G(2, 7, 8, 13, M(s[12]), M(s[13]));
        B2S_G(3, 4, 9, 14, M(s[14]), M(s[15]));
    }
    for (int i = 0; i < 8; i++)
        h[i] ^= v[i] ^ v[i + 8];
}

int grx2_blake2s_init(grx2_blake2s_t *ctx, size_t outlen, const void *key, size_t keylen)
{
    if (outlen == 0 || outlen > 32 || keylen > 32)
        return -1;
    for (int i = 0; i < 8; i++)
        ctx->h[i] = GRX2_B2S_IV[i];
    ctx->h[0] ^= 0x01010000u ^ ((uint32_t)keylen << 8) ^ (uint32_t)outlen;
    ctx->t[0] = ctx->t[1] = 0;
    ctx->c = 0;
    ctx->outlen = outlen;
    memset(ctx->b, 0, sizeof ctx->b);
    if (keylen > 0) {
        grx2_blake2s_update(ctx, key, keylen);
        ctx->c = 64; /* the key block is a full block */
    }
    return 0;
}

void grx2_blake2s_update(grx2_blake2s_t *ctx, const void *in, size_t inlen)
{
    const uint8_t *p = (const uint8_t *)in;
    for (size_t i = 0; i < inlen; i++) {
        if (ctx->c == 64) {
            ctx->t[0] += 64;
            if (ctx->t[0] < 64)
                ctx->t[1]++;
            grx2_b2s_compress(ctx->h, ctx->b, ctx->t[0], ctx->t[1], 0);
            ctx->c = 0;
            memset(ctx->b, 0, sizeof ctx->b);
        }
        ctx->b[ctx->c++] = p[i];
    }
}

void grx2_blake2s_final(grx2_blake2s_t *ctx, void *out)
{
    ctx->t[0] += (uint32_t)ctx->c;
    if (ctx->t[0] < ctx->c)
        ctx->t[1]++;
    while (ctx->c < 64)
        ctx->b[ctx->c++] = 0;
    grx2_b2s_compress(ctx->h, ctx->b, ctx->t[0], ctx->t[1], 1);
    for (size_t i = 0; i < ctx->outlen; i++)
        ((uint8_t *)out)[i] = (uint8_t)(ctx->h[i >> 2] >> (8 * (i & 3)));
}

int grx2_blake2s(void *out, size_t outlen, const void *key, size_t keylen, const void *in,
                 size_t inlen)
{
    grx2_blake2s_t ctx;
    if (grx2_blake2s_init(&ctx, outlen, key, keylen))
        return -1;
    grx2_blake2s_update(&ctx, in, inlen);
    grx2_blake2s_final(&ctx, out);
    return 0;
}

