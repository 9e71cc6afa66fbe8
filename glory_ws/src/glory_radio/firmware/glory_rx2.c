/* Glory radio protocol v2 receiver: see glory_rx2.h and docs/radio_protocol.md (part II).
 * Over 500 lines because it holds the whole receiver in one compilation unit for the
 * microcontroller: BLAKE2s, framing, and the rules (each section mirrors one Python module). */
#include "glory_rx2.h"

#include <string.h>

/* ------------------------------------------------------------------ BLAKE2s, RFC 7693 */

static const uint32_t B2S_IV[8] = {0x6A09E667u, 0xBB67AE85u, 0x3C6EF372u, 0xA54FF53Au,
                                   0x510E527Fu, 0x9B05688Cu, 0x1F83D9ABu, 0x5BE0CD19u};
static const uint8_t B2S_SIGMA[10][16] = {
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

static uint32_t rotr32(uint32_t x, unsigned n) { return (x >> n) | (x << (32 - n)); }

static uint32_t load32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

#define B2S_G(a, b, c, d, x, y)                                                                   \
    do {                                                                                      \
        v[a] = v[a] + v[b] + (x);                                                             \
        v[d] = rotr32(v[d] ^ v[a], 16);                                                       \
        v[c] = v[c] + v[d];                                                                   \
        v[b] = rotr32(v[b] ^ v[c], 12);                                                       \
        v[a] = v[a] + v[b] + (y);                                                             \
        v[d] = rotr32(v[d] ^ v[a], 8);                                                        \
        v[c] = v[c] + v[d];                                                                   \
        v[b] = rotr32(v[b] ^ v[c], 7);                                                        \
    } while (0)

/* One compression of the 64-byte block `b` into h, with byte count t and the last flag. */
static void b2s_compress(uint32_t h[8], const uint8_t b[64], uint32_t t0, uint32_t t1, int last)
{
    uint32_t v[16], m[16];
    for (int i = 0; i < 8; i++) {
        v[i] = h[i];
        v[i + 8] = B2S_IV[i];
    }
    v[12] ^= t0;
    v[13] ^= t1;
    if (last)
        v[14] = ~v[14];
    for (int i = 0; i < 16; i++)
        m[i] = load32(b + 4 * i);
    for (int r = 0; r < 10; r++) {
        const uint8_t *s = B2S_SIGMA[r];
        B2S_G(0, 4, 8, 12, m[s[0]], m[s[1]]);
        B2S_G(1, 5, 9, 13, m[s[2]], m[s[3]]);
        B2S_G(2, 6, 10, 14, m[s[4]], m[s[5]]);
        B2S_G(3, 7, 11, 15, m[s[6]], m[s[7]]);
        B2S_G(0, 5, 10, 15, m[s[8]], m[s[9]]);
        B2S_G(1, 6, 11, 12, m[s[10]], m[s[11]]);
        B2S_G(2, 7, 8, 13, m[s[12]], m[s[13]]);
        B2S_G(3, 4, 9, 14, m[s[14]], m[s[15]]);
    }
    for (int i = 0; i < 8; i++)
        h[i] ^= v[i] ^ v[i + 8];
}

int grx2_blake2s_init(grx2_blake2s_t *ctx, size_t outlen, const void *key, size_t keylen)
{
    if (outlen == 0 || outlen > 32 || keylen > 32)
        return -1;
    for (int i = 0; i < 8; i++)
        ctx->h[i] = B2S_IV[i];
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
            b2s_compress(ctx->h, ctx->b, ctx->t[0], ctx->t[1], 0);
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
    b2s_compress(ctx->h, ctx->b, ctx->t[0], ctx->t[1], 1);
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

/* The MAC: BLAKE2s-32 keyed with the 16-byte key, over version | counter (big-endian) | head |
 * body. The key block is compressed once in grx2_init (s->hk): one compression per frame. */
void grx2_mac(const grx2_t *s, uint32_t counter, uint8_t head, const uint8_t *body,
              uint8_t body_len, uint8_t tag[GRX2_MAC_BYTES])
{
    uint8_t block[64];
    uint32_t h[8];
    memset(block, 0, sizeof block);
    block[0] = GRX2_VERSION;
    block[1] = (uint8_t)(counter >> 24);
    block[2] = (uint8_t)(counter >> 16);
    block[3] = (uint8_t)(counter >> 8);
    block[4] = (uint8_t)counter;
    block[5] = head;
    memcpy(block + 6, body, body_len);
    memcpy(h, s->hk, sizeof h);
    b2s_compress(h, block, 64u + 6u + body_len, 0, 1);
    for (int i = 0; i < (int)GRX2_MAC_BYTES; i++)
        tag[i] = (uint8_t)(h[0] >> (8 * i));
}

/* ------------------------------------------------------------------ framing */

static int cobs_decode(const uint8_t *in, uint16_t len, uint8_t *out)
{
    uint16_t i = 0, o = 0;
    while (i < len) {
        uint8_t code = in[i++];
        if (code == 0 || i + code - 1 > len)
            return -1;
        for (uint8_t k = 1; k < code; k++)
            out[o++] = in[i++];
        if (code != 0xFF && i < len)
            out[o++] = 0;
    }
    return o;
}

/* Codes of a steps field (len 0..8 bytes, base 82, 5 per 4 bytes): count, or -1 (not
 * canonical). */
static int unpack_steps(const uint8_t *p, uint8_t len, uint8_t codes[GRX2_MAX_BATCH])
{
    static const uint8_t cap_of[5] = {0, 1, 2, 3, 5};
    int n = 0;
    uint8_t pos = 0;
    while (pos < len) {
        uint8_t nbytes = (uint8_t)(len - pos < 4 ? len - pos : 4);
        int last = pos + nbytes == len;
        uint32_t value = 0;
        for (int i = nbytes - 1; i >= 0; i--)
            value = (value << 8) | p[pos + i];
        uint8_t cap = last ? cap_of[nbytes] : 5, digits[5], nd;
        for (nd = 0; nd < cap; nd++) {
            digits[nd] = (uint8_t)(value % 82u);
            value /= 82u;
        }
        if (value)
            return -1;
        while (nd && digits[nd - 1] == 81)
            nd--;
        if (nd != cap && !(last && nbytes == 4 && nd == 4))
            return -1;
        for (uint8_t i = 0; i < nd; i++) {
            if (digits[i] == 81)
                return -1;
            codes[n++] = digits[i];
        }
        pos = (uint8_t)(pos + nbytes);
    }
    return n;
}

/* A stop body (runs): 0 if well-formed, -1 (length) or -2 (code). */
static int check_stop(const uint8_t *p, uint8_t len)
{
    if (len % 2 || len > 2 * GRX2_MAX_RUNS)
        return -1;
    uint16_t total = 0;
    for (uint8_t i = 0; i < len; i += 2) {
        if (p[i] > 80 || p[i + 1] == 0)
            return -2;
        total = (uint16_t)(total + p[i + 1]);
    }
    return total > GRX2_MAX_STOP_STEPS ? -2 : 0;
}

/* ------------------------------------------------------------------ the rules */

static void hold(int8_t d[4]) { memset(d, 0, 4); }

static void unpack(uint8_t code, int8_t d[4])
{
    for (int i = 0; i < 4; i++) {
        d[i] = (int8_t)(code % 3) - 1;
        code /= 3;
    }
}

static int pending(const grx2_t *s) { return s->q_len || s->play_run < s->play_n || s->hold_pending; }

static void wake(grx2_t *s, uint32_t now_us)
{
    uint32_t earliest = s->have_last_exec ? s->last_exec_us + s->catchup_period_us : now_us;
    s->next_due_us = (int32_t)(earliest - now_us) > 0 ? earliest : now_us;
}

static void enqueue(grx2_t *s, uint8_t code, uint32_t counter, uint8_t index, uint32_t now_us)
{
    if (!pending(s))
        wake(s, now_us);
    if (s->q_len >= s->playout_depth) {
        s->q_head = (uint16_t)((s->q_head + 1) % GRX2_MAX_QUEUE);
        s->q_len--;
        s->playout_overflow++;
    }
    uint16_t k = (uint16_t)((s->q_head + s->q_len) % GRX2_MAX_QUEUE);
    s->q_code[k] = code;
    s->q_counter[k] = counter;
    s->q_index[k] = index;
    s->q_len++;
}

void grx2_init(grx2_t *s, const uint8_t key[16], uint32_t watchdog_us, uint32_t period_us,
               uint32_t catchup_period_us, uint32_t stop_max_age_us, uint32_t reserve, uint16_t playout_depth,
               uint64_t nv_floor, void (*nv_write)(void *, uint64_t), void *nv_ctx,
               uint32_t now_us)
{
    uint8_t block[64];
    memset(s, 0, sizeof *s);
    s->watchdog_us = watchdog_us;
    s->period_us = period_us;
    s->catchup_period_us = catchup_period_us;
    s->stop_max_age_us = stop_max_age_us;
    s->reserve = reserve;
    s->playout_depth = playout_depth > GRX2_MAX_QUEUE ? GRX2_MAX_QUEUE : playout_depth;
    for (int i = 0; i < 8; i++)
        s->hk[i] = B2S_IV[i];
    s->hk[0] ^= 0x01010000u ^ (16u << 8) ^ GRX2_MAC_BYTES;
    memset(block, 0, sizeof block);
    memcpy(block, key, 16);
    b2s_compress(s->hk, block, 64, 0, 0);
    s->next_ctr = nv_floor;
    s->reserved = nv_floor;
    s->boot_floor = nv_floor;
    s->last_valid_us = now_us;
    s->next_due_us = now_us;
    s->nv_write = nv_write;
    s->nv_ctx = nv_ctx;
    s->state = GRX2_WAITING;
}

static int on_frame(grx2_t *s, const uint8_t *payload, int len, uint32_t now_us)
{
    uint8_t head = payload[0], pos = 1, codes[GRX2_MAX_BATCH], tag[GRX2_MAC_BYTES];
    uint64_t c;
    if (head & 0x80) {
        c = ((uint64_t)payload[1] << 24) | ((uint32_t)payload[2] << 16) |
            ((uint32_t)payload[3] << 8) | payload[4];
        pos = 5;
        if (c < s->next_ctr) {
            if (!s->accepted_since_boot && c + s->reserve >= s->boot_floor) {
                s->boot_gap++;
                return GRX2_BOOT_GAP;
            }
            s->stale_counter++;
            return GRX2_STALE;
        }
    } else {
        if (!s->synced) {
            s->unsynced++;
            return GRX2_UNSYNCED;
        }
        uint64_t last = s->next_ctr - 1;
        uint8_t delta = (uint8_t)(((head & 63u) - (uint8_t)last) & 63u);
        c = last + (delta ? delta : 64u);
    }
    const uint8_t *body = payload + pos;
    uint8_t body_len = (uint8_t)(len - pos - (int)GRX2_MAC_BYTES);
    grx2_mac(s, (uint32_t)c, head, body, body_len, tag);
    if (memcmp(tag, payload + len - GRX2_MAC_BYTES, GRX2_MAC_BYTES) != 0) {
        s->mac_fail++;
        return GRX2_MAC_FAIL;
    }
    if (c >= s->reserved) {
        /* Durable before anything executes. */
        s->reserved = c + s->reserve;
        if (s->nv_write)
            s->nv_write(s->nv_ctx, s->reserved);
        s->nv_writes++;
    }
    if (s->accepted_since_boot) {
        uint64_t jump = c - s->next_ctr;
        if (jump > 0 && jump <= 63)
            s->lost_frames += (uint32_t)jump;
        else if (jump > 63)
            s->counter_jumps++;
    }
    s->next_ctr = c + 1;
    s->accepted_since_boot = s->synced = s->link_alive = 1;
    s->last_valid_us = now_us;
    s->frames_ok++;
    if (head & 0x40) {
        s->stop_frames++;
        memcpy(s->stop_runs, body, body_len);
        s->stop_n = (uint8_t)(body_len / 2);
        s->stop_counter = (uint32_t)c;
        s->stop_rx_us = now_us;
        if (s->state != GRX2_STOPPING)
            s->state = GRX2_RUNNING;
        return GRX2_ACCEPTED;
    }
    int n = unpack_steps(body, body_len, codes);
    if (s->state == GRX2_STOPPING && n) {
        s->play_n = 0;
        s->play_run = 0;
        s->hold_pending = 0;
    }
    if (n || s->state != GRX2_STOPPING)
        s->state = GRX2_RUNNING;
    if (!n) {
        s->heartbeats++;
        if (!pending(s) && s->state == GRX2_RUNNING)
            hold(s->prev);
        return GRX2_ACCEPTED;
    }
    s->last_step_rx_us = now_us;
    s->have_step_rx = 1;
    s->last_batch = (uint8_t)n;
    for (int i = 0; i < n; i++)
        enqueue(s, codes[i], (uint32_t)c, (uint8_t)i, now_us);
    return GRX2_ACCEPTED;
}

int grx2_feed(grx2_t *s, uint8_t byte, uint32_t now_us)
{
    uint8_t payload[GRX2_MAX_PAYLOAD + 1], codes[GRX2_MAX_BATCH];
    if (byte != 0) {
        if (s->n < sizeof s->buf)
            s->buf[s->n] = byte;
        if (s->n < 0xFFFFu)
            s->n++;
        return GRX2_NO_FRAME;
    }
    uint16_t n = s->n;
    s->n = 0;
    if (n == 0)
        return GRX2_NO_FRAME;
    if (n < GRX2_MIN_PAYLOAD + 1 || n > GRX2_MAX_PAYLOAD + 1) {
        s->rejected_length++;
        return GRX2_NO_FRAME;
    }
    int len = cobs_decode(s->buf, n, payload);
    if (len < 0) {
        s->rejected_cobs++;
        return GRX2_NO_FRAME;
    }
    if (len < (int)GRX2_MIN_PAYLOAD || len > (int)GRX2_MAX_PAYLOAD) {
        s->rejected_length++;
        return GRX2_NO_FRAME;
    }
    uint8_t head = payload[0], pos = 1;
    if (head & 0x80) {
        if (len < (int)GRX2_MIN_PAYLOAD + 4) {
            s->rejected_length++;
            return GRX2_NO_FRAME;
        }
        if ((payload[4] & 63u) != (head & 63u)) {
            s->rejected_format++;
            return GRX2_NO_FRAME;
        }
        pos = 5;
    }
    uint8_t body_len = (uint8_t)(len - pos - (int)GRX2_MAC_BYTES);
    if (head & 0x40) {
        int r = check_stop(payload + pos, body_len);
        if (r == -1) {
            s->rejected_length++;
            return GRX2_NO_FRAME;
        }
        if (r == -2) {
            s->rejected_code++;
            return GRX2_NO_FRAME;
        }
    } else {
        if (body_len > 8) {
            s->rejected_length++;
            return GRX2_NO_FRAME;
        }
        if (unpack_steps(payload + pos, body_len, codes) < 0) {
            s->rejected_code++;
            return GRX2_NO_FRAME;
        }
    }
    s->frames_wellformed++;
    return on_frame(s, payload, len, now_us);
}

static void trigger_stop(grx2_t *s, uint32_t now_us)
{
    if (!pending(s))
        wake(s, now_us);
    if (s->stop_n && (uint32_t)(now_us - s->stop_rx_us) <= s->stop_max_age_us + s->watchdog_us) {
        s->stop_run_count++;
        memcpy(s->play_runs, s->stop_runs, sizeof s->play_runs);
        s->play_n = s->stop_n;
        s->play_run = s->play_k = 0;
        s->play_index = 0;
        s->play_counter = s->stop_counter;
    }
    s->stop_n = 0;
    s->hold_pending = 1;
}

static int play(grx2_t *s, uint32_t now_us, grx2_applied_t *out, int n, int max_out)
{
    while (n < max_out && pending(s) && (int32_t)(now_us - s->next_due_us) >= 0) {
        uint8_t code, reason;
        int64_t counter;
        int16_t index;
        if (s->q_len) {
            code = s->q_code[s->q_head];
            counter = s->q_counter[s->q_head];
            index = s->q_index[s->q_head];
            reason = GRX2_STEP;
            s->q_head = (uint16_t)((s->q_head + 1) % GRX2_MAX_QUEUE);
            s->q_len--;
        } else if (s->play_run < s->play_n) {
            code = s->play_runs[2 * s->play_run];
            counter = s->play_counter;
            index = (int16_t)s->play_index++;
            reason = GRX2_STOP;
            if (++s->play_k == s->play_runs[2 * s->play_run + 1]) {
                s->play_run++;
                s->play_k = 0;
            }
        } else {
            s->hold_pending = 0;
            code = GRX2_HOLD_CODE;
            counter = -1;
            index = 0;
            reason = GRX2_WATCHDOG;
        }
        int8_t d[4];
        unpack(code, d);
        if (reason == GRX2_STOP)
            s->stop_steps++;
        if (reason == GRX2_WATCHDOG) {
            hold(d);
        } else {
            for (int i = 0; i < 4; i++) {
                if (s->prev[i] * d[i] < 0) {
                    s->refused_reversal++;
                    hold(d);
                    reason = GRX2_REVERSAL;
                    break;
                }
            }
        }
        if (reason != GRX2_WATCHDOG)
            s->steps++;
        memcpy(s->prev, d, 4);
        grx2_applied_t *a = &out[n++];
        memcpy(a->directions, d, 4);
        a->counter = counter;
        a->index = index;
        a->reason = reason;
        a->t_us = s->next_due_us;
        s->last_exec_us = s->next_due_us;
        s->have_last_exec = 1;
        /* A backlog (a whole frame's worth still waiting) drains at the faster clock. */
        s->next_due_us +=
            (s->last_batch && s->q_len >= s->last_batch) ? s->catchup_period_us : s->period_us;
    }
    return n;
}

int grx2_tick(grx2_t *s, uint32_t now_us, grx2_applied_t *out, int max_out)
{
    int n = play(s, now_us, out, 0, max_out);
    if (s->link_alive && (uint32_t)(now_us - s->last_valid_us) > s->watchdog_us) {
        s->watchdog_trips++;
        s->link_alive = s->synced = 0;
        s->have_step_rx = 0;
        if (s->state != GRX2_STOPPING) {
            s->dropped_on_watchdog += s->q_len;
            s->q_len = 0;
            trigger_stop(s, now_us);
        }
        s->state = GRX2_STOPPING;
    } else if (s->have_step_rx && !pending(s) &&
               (uint32_t)(now_us - s->last_step_rx_us) > s->watchdog_us) {
        s->have_step_rx = 0;
        if (s->stop_n &&
            (uint32_t)(now_us - s->stop_rx_us) <= s->stop_max_age_us + s->watchdog_us) {
            trigger_stop(s, now_us);
            s->state = GRX2_STOPPING;
        }
    }
    n = play(s, now_us, out, n, max_out);
    if (s->state == GRX2_STOPPING && !pending(s))
        s->state = s->link_alive ? GRX2_RUNNING : GRX2_HOLDING;
    return n;
}

void grx2_counters(const grx2_t *s, uint32_t out[GRX2_N_COUNTERS])
{
    const uint32_t c[GRX2_N_COUNTERS] = {
        s->frames_wellformed, s->rejected_length, s->rejected_cobs,  s->rejected_format,
        s->rejected_code,     s->frames_ok,       s->mac_fail,       s->stale_counter,
        s->boot_gap,          s->unsynced,        s->lost_frames,    s->counter_jumps,
        s->steps,             s->heartbeats,      s->stop_frames,    s->stop_run_count,
        s->stop_steps,        s->refused_reversal, s->watchdog_trips, s->playout_overflow,
        s->dropped_on_watchdog, s->nv_writes};
    memcpy(out, c, sizeof c);
}
