/* Glory radio protocol v2 receiver: see glory_rx2.h and docs/radio_protocol.md (part I).
 * The framing, the robot's clock (freshness), the loss monitor and the rules, each section
 * mirroring one Python module (protocol_v2, robot_clock, loss, mcu_v2); BLAKE2s is in
 * grx2_blake2s.c. */
#include "glory_rx2.h"

#include <string.h>

#define C(name) (s->c[GRX2_C_##name])

/* Profiling hooks around the MAC (the AVR firmware raises a pin, which the simulator times);
 * nothing in other builds. */
#ifndef GRX2_MAC_ENTER
#define GRX2_MAC_ENTER()
#define GRX2_MAC_EXIT()
#endif

/* The MAC: BLAKE2s-32 keyed with the 16-byte key, over version | counter (5 bytes, big-endian)
 * | head | fseq (long frames) | body. The key block is compressed once in grx2_init (s->hk):
 * one compression per frame. */
void grx2_mac(const grx2_t *s, uint64_t counter, uint8_t head, const uint8_t *fseq,
              const uint8_t *body, uint8_t body_len, uint8_t tag[GRX2_MAC_BYTES])
{
    uint8_t block[64];
    uint32_t h[8];
    uint8_t n = 7;
    memset(block, 0, sizeof block);
    block[0] = GRX2_VERSION;
    for (int i = 0; i < 5; i++)
        block[1 + i] = (uint8_t)(counter >> (8 * (4 - i)));
    block[6] = head;
    if (fseq) {
        block[7] = fseq[0];
        block[8] = fseq[1];
        n = 9;
    }
    memcpy(block + n, body, body_len);
    GRX2_MAC_ENTER();
    memcpy(h, s->hk, sizeof h);
    grx2_b2s_compress(h, block, 64u + n + body_len, 0, 1);
    GRX2_MAC_EXIT();
    for (int i = 0; i < (int)GRX2_MAC_BYTES; i++)
        tag[i] = (uint8_t)(h[0] >> (8 * i));
}

/* Constant time: the time taken does not depend on where the tags differ. */
static int tag_equal(const uint8_t *a, const uint8_t *b)
{
    uint8_t d = 0;
    for (unsigned i = 0; i < GRX2_MAC_BYTES; i++)
        d |= (uint8_t)(a[i] ^ b[i]);
    return d == 0;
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
    /* empty (a clear), or the age byte and 1..8 runs */
    if (len == 0)
        return 0;
    if (len % 2 == 0 || len > 1 + 2 * GRX2_MAX_RUNS)
        return -1;
    uint16_t total = 0;
    for (uint8_t i = 1; i < len; i += 2) {
        if (p[i] > 80 || p[i + 1] == 0)
            return -2;
        total = (uint16_t)(total + p[i + 1]);
    }
    return total > GRX2_MAX_STOP_STEPS ? -2 : 0;
}

/* ------------------------------------------------------------------ the robot's clock */

/* Make the clock read t: written to the RTC, or kept in RAM if that fails. */
static void clock_set(grx2_t *s, int64_t t)
{
    uint64_t raw = 0;
    if (s->hw.clock_write(s->hw.ctx, (uint64_t)t) == 0) {
        s->ram_us = 0;
        return;
    }
    C(RTC_WRITE_FAIL)++;
    if (s->hw.clock_read(s->hw.ctx, &raw))
        raw = 0;
    s->ram_us = t - (int64_t)raw;
}

/* The robot's clock [us since 1970] in *t; 0, or -1 when the RTC lost time. Its first reading
 * is raised to the floor (the last accepted frame's time) if behind it, and starts the drift
 * allowance there. */
static int clock_now(grx2_t *s, int64_t *t)
{
    uint64_t raw;
    if (s->hw.clock_read(s->hw.ctx, &raw))
        return -1;
    *t = (int64_t)raw + s->ram_us;
    if (!s->ref_valid) {
        if (*t < s->floor_us) {
            clock_set(s, s->floor_us);
            *t = s->floor_us;
        }
        s->ref_us = s->floor_us ? s->floor_us : *t;
        s->ref_valid = 1;
    }
    return 0;
}

/* How far the clock may still move back: the rated drift since it last agreed, capped. */
static int64_t allowance(grx2_t *s, int64_t now)
{
    if (s->cfg.drift_ppm == 0)
        return 0;
    if (s->ref_us < now - s->pull_span_us)
        s->ref_us = now - s->pull_span_us;
    int64_t d = now - s->ref_us;
    if (d < (int64_t)s->allow_zero_us) /* d * drift < 10^6: 0, as the division below */
        return 0;
    return d * (int64_t)s->cfg.drift_ppm / 1000000;
}

static int judge(grx2_t *s, uint64_t counter)
{
    int64_t now;
    if (clock_now(s, &now)) {
        C(NO_CLOCK)++;
        return GRX2_NO_CLOCK;
    }
    int64_t lag = now - (int64_t)(counter * GRX2_TICK_US);
    if (lag > s->cfg.max_age_us + allowance(s, now)) {
        C(STALE_TIME)++;
        return GRX2_STALE_TIME;
    }
    if (-lag > s->cfg.max_lead_us) {
        C(AHEAD_TIME)++;
        return GRX2_AHEAD_TIME;
    }
    return GRX2_ACCEPTED;
}

/* An authentic, fresh frame: forward to it, or back within the drift allowance. */
static void clock_accept(grx2_t *s, uint64_t counter)
{
    int64_t now, move;
    if (clock_now(s, &now))
        return;
    int64_t lag = now - (int64_t)(counter * GRX2_TICK_US);
    if (lag < 0) {
        move = -lag;
        s->ref_us += move;
        C(CLOCK_FORWARD_US) += (uint64_t)move;
        if (move > GRX2_JUMP_US)
            C(CLOCK_JUMPS)++;
    } else {
        int64_t a = allowance(s, now);
        move = -(lag < a ? lag : a);
        if (move) {
            s->ref_us += -move * 1000000 / (int64_t)s->cfg.drift_ppm;
            C(CLOCK_BACK_US) += (uint64_t)-move;
        }
    }
    if (move) {
        s->ram_us += move;
        if (s->ram_us >= (int64_t)GRX2_TICK_US || s->ram_us <= -(int64_t)GRX2_TICK_US)
            clock_set(s, now + move);
    }
}

/* ------------------------------------------------------------------ the loss monitor */

/* One accepted frame (fseq: a long one's, or NULL): 0 no verdict, 1 ok, 2 trip. */
static int loss_on_frame(grx2_t *s, const uint8_t *fseq, uint32_t now_us)
{
    if (!s->loss_anchor) {
        if (fseq) {
            s->loss_anchor = 1;
            s->anchor_fseq = (uint16_t)(fseq[0] << 8 | fseq[1]);
            s->anchor_us = now_us;
            s->loss_received = 0;
        }
        return 0;
    }
    s->loss_received++;
    if (!fseq)
        return 0;
    uint32_t elapsed = now_us - s->anchor_us;
    if (elapsed < s->cfg.loss_window_us)
        return 0;
    uint16_t f = (uint16_t)(fseq[0] << 8 | fseq[1]);
    uint32_t sent = (uint16_t)(f - s->anchor_fseq), received = s->loss_received;
    s->anchor_fseq = f;
    s->anchor_us = now_us;
    s->loss_received = 0;
    if (received > sent ||
        (uint64_t)sent > (uint64_t)GRX2_MAX_FRAME_RATE * (elapsed / 1000u + 1000u) / 1000u) {
        C(LOSS_RESETS)++;
        return 0;
    }
    uint32_t lost = sent - received, permille = sent ? lost * 1000u / sent : 0;
    C(LOST_FRAMES) += lost;
    C(LOSS_WINDOWS)++;
    if (sent >= 8 && permille > s->cfg.max_loss_permille) {
        C(LOSS_TRIPS)++;
        return 2;
    }
    return 1;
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
    uint32_t earliest = s->have_last_exec ? s->last_exec_us + s->cfg.catchup_period_us : now_us;
    s->next_due_us = (int32_t)(earliest - now_us) > 0 ? earliest : now_us;
}

static void enqueue(grx2_t *s, uint8_t code, uint64_t counter, uint8_t index, uint32_t now_us)
{
    if (!pending(s))
        wake(s, now_us);
    if (s->q_len >= s->cfg.playout_depth) {
        s->q_head = (uint16_t)((s->q_head + 1) % GRX2_MAX_QUEUE);
        s->q_len--;
        C(PLAYOUT_OVERFLOW)++;
    }
    uint16_t k = (uint16_t)((s->q_head + s->q_len) % GRX2_MAX_QUEUE);
    s->q_code[k] = code;
    s->q_counter[k] = (uint32_t)counter;
    s->q_index[k] = index;
    s->q_len++;
}

int grx2_init(grx2_t *s, const uint8_t key[16], const grx2_config_t *cfg, uint64_t nv_floor,
              const grx2_hw_t *hw, uint32_t now_us)
{
    uint8_t block[64];
    memset(s, 0, sizeof *s);
    s->cfg = *cfg;
    if (s->cfg.playout_depth > GRX2_MAX_QUEUE)
        s->cfg.playout_depth = GRX2_MAX_QUEUE;
    s->state = GRX2_WAITING;
    s->last_valid_us = s->next_due_us = s->last_long_rx_us = now_us;
    if (!hw || !hw->nv_write || !hw->clock_read || !hw->clock_write) {
        s->exhausted = 1; /* no reboot protection, no clock: refuse everything */
        return -1;
    }
    s->hw = *hw;
    if (s->cfg.drift_ppm) {
        s->pull_span_us = s->cfg.max_pullback_us * 1000000 / (int64_t)s->cfg.drift_ppm;
        s->allow_zero_us = (1000000u + s->cfg.drift_ppm - 1) / s->cfg.drift_ppm;
    }
    for (int i = 0; i < 8; i++)
        s->hk[i] = GRX2_B2S_IV[i];
    s->hk[0] ^= 0x01010000u ^ (16u << 8) ^ GRX2_MAC_BYTES;
    memset(block, 0, sizeof block);
    memcpy(block, key, 16);
    grx2_b2s_compress(s->hk, block, 64, 0, 0);
    s->next_ctr = s->reserved = s->boot_floor = nv_floor;
    s->exhausted = nv_floor > GRX2_COUNTER_MAX - GRX2_COUNTER_TOP_WINDOW;
    /* The clock: never behind the time of the last accepted frame (the reservation's start). */
    uint64_t lead = s->cfg.nv_lead ? s->cfg.nv_lead : s->cfg.reserve;
    s->floor_us = nv_floor ? (int64_t)((nv_floor > lead ? nv_floor - lead : 0) * GRX2_TICK_US) : 0;
    int64_t t;
    clock_now(s, &t);
    return 0;
}

static void unsync(grx2_t *s)
{
    s->synced = 0;
    s->loss_anchor = 0;
    s->loss_received = 0;
}

/* The stored stop sequence was computed recently on the robot's clock (its frame's time
 * less the age the frame states). */
static int stop_fresh(grx2_t *s)
{
    int64_t now;
    if (clock_now(s, &now))
        return 0;
    int64_t limit = (int64_t)s->cfg.stop_max_age_us + (int64_t)s->cfg.watchdog_us;
    int64_t computed = ((int64_t)s->stop_counter - (int64_t)s->stop_age) * (int64_t)GRX2_TICK_US;
    return now - computed <= limit;
}

static void trigger_stop(grx2_t *s, uint32_t now_us)
{
    if (!pending(s))
        wake(s, now_us);
    if (s->stop_n && stop_fresh(s)) {
        C(STOP_RUNS)++;
        memcpy(s->play_runs, s->stop_runs, sizeof s->play_runs);
        s->play_n = s->stop_n;
        s->play_run = s->play_k = 0;
        s->play_index = 0;
        s->play_counter = s->stop_counter;
    }
    s->stop_n = 0;
    s->hold_pending = 1;
}

/* As on a lost link: drop the queued steps, run the stop sequence (if fresh), then hold. */
static void lose_link(grx2_t *s, uint32_t now_us)
{
    s->link_alive = 0;
    unsync(s);
    s->have_step_rx = 0;
    if (s->state != GRX2_STOPPING) {
        C(DROPPED_ON_WATCHDOG) += s->q_len;
        s->q_len = 0;
        trigger_stop(s, now_us);
    }
    s->state = GRX2_STOPPING;
}

/* The full counter of a frame (*c), or why it is refused (before any MAC). */
static int counter_of(grx2_t *s, const uint8_t *payload, uint32_t now_us, uint64_t *c)
{
    uint8_t head = payload[0];
    if (s->exhausted) {
        C(EXHAUSTED)++;
        return GRX2_EXHAUSTED;
    }
    if (head & 0x80) {
        *c = 0;
        for (int i = 1; i <= 5; i++)
            *c = *c << 8 | payload[i];
        if (*c < s->next_ctr) {
            if (!s->accepted_since_boot && *c + s->cfg.reserve >= s->boot_floor) {
                C(BOOT_GAP)++;
                return GRX2_BOOT_GAP;
            }
            C(STALE_COUNTER)++;
            return GRX2_STALE;
        }
        return GRX2_ACCEPTED;
    }
    if (s->synced && now_us - s->last_long_rx_us > s->cfg.sync_timeout_us)
        unsync(s);
    if (!s->synced) {
        C(UNSYNCED)++;
        return GRX2_UNSYNCED;
    }
    uint64_t last = s->next_ctr - 1;
    uint8_t delta = (uint8_t)(((head & 63u) - (uint8_t)last) & 63u);
    *c = last + (delta ? delta : 64u);
    if (*c > GRX2_COUNTER_MAX) {
        C(BEYOND_TOP)++;
        return GRX2_STALE;
    }
    return GRX2_ACCEPTED;
}

/* Store a stop sequence or queue the steps of an accepted frame. */
static void take(grx2_t *s, uint8_t head, const uint8_t *body, uint8_t body_len, uint64_t c,
                 uint32_t now_us)
{
    uint8_t codes[GRX2_MAX_BATCH];
    if (head & 0x40) {
        C(STOP_FRAMES)++;
        s->stop_n = 0;
        s->stop_age = 0;
        if (body_len) {
            s->stop_age = body[0];
            memcpy(s->stop_runs, body + 1, (size_t)(body_len - 1));
            s->stop_n = (uint8_t)((body_len - 1) / 2);
        }
        s->stop_counter = c;
        if (s->state != GRX2_STOPPING)
            s->state = GRX2_RUNNING;
        return;
    }
    int n = unpack_steps(body, body_len, codes);
    if (s->probation) {
        C(DROPPED_ON_PROBATION) += (uint64_t)n;
        return;
    }
    if (s->state == GRX2_STOPPING && n) {
        s->play_n = 0;
        s->play_run = 0;
        s->hold_pending = 0;
    }
    if (n || s->state != GRX2_STOPPING)
        s->state = GRX2_RUNNING;
    if (!n) {
        C(HEARTBEATS)++;
        if (!pending(s) && s->state == GRX2_RUNNING)
            hold(s->prev);
        return;
    }
    s->last_step_rx_us = now_us;
    s->have_step_rx = 1;
    s->last_batch = (uint8_t)n;
    for (int i = 0; i < n; i++)
        enqueue(s, codes[i], c, (uint8_t)i, now_us);
}

static int on_frame(grx2_t *s, const uint8_t *payload, int len, uint32_t now_us)
{
    uint8_t head = payload[0], tag[GRX2_MAC_BYTES];
    uint8_t pos = (head & 0x80) ? 1 + GRX2_LONG_FIELDS : 1;
    const uint8_t *fseq = (head & 0x80) ? payload + 1 + GRX2_COUNTER_BYTES : NULL;
    uint64_t c = 0;
    int r = counter_of(s, payload, now_us, &c);
    if (r != GRX2_ACCEPTED)
        return r;
    if ((r = judge(s, c)) != GRX2_ACCEPTED)
        return r;
    const uint8_t *body = payload + pos;
    uint8_t body_len = (uint8_t)(len - pos - (int)GRX2_MAC_BYTES);
    grx2_mac(s, c, head, fseq, body, body_len, tag);
    if (!tag_equal(tag, payload + len - GRX2_MAC_BYTES)) {
        C(MAC_FAIL)++;
        return GRX2_MAC_FAIL;
    }
    if (c > GRX2_COUNTER_MAX - GRX2_COUNTER_TOP_WINDOW) {
        s->exhausted = 1;
        C(EXHAUSTED)++;
        return GRX2_EXHAUSTED;
    }
    if (c >= s->reserved) {
        /* Durable before anything executes; no accept without it. */
        if (s->hw.nv_write(s->hw.ctx, c + s->cfg.reserve)) {
            C(NV_FAIL)++;
            return GRX2_NV_FAIL;
        }
        s->reserved = c + s->cfg.reserve;
        C(NV_WRITES)++;
    }
    clock_accept(s, c);
    s->next_ctr = c + 1;
    s->accepted_since_boot = 1;
    if (head & 0x80)
        s->last_long_rx_us = now_us;
    s->synced = s->link_alive = 1;
    s->last_valid_us = now_us;
    C(FRAMES_OK)++;
    int verdict = loss_on_frame(s, fseq, now_us);
    if (verdict == 2) {
        uint8_t codes[GRX2_MAX_BATCH];
        lose_link(s, now_us);
        s->probation = 1;
        if (!(head & 0x40))
            C(DROPPED_ON_PROBATION) += (uint64_t)unpack_steps(body, body_len, codes);
        return GRX2_ACCEPTED;
    }
    if (verdict == 1)
        s->probation = 0;
    take(s, head, body, body_len, c, now_us);
    return GRX2_ACCEPTED;
}

/* The structure of a decoded payload (not its MAC): 0, or the counter to raise. */
static int check_payload(const uint8_t *payload, int len)
{
    uint8_t codes[GRX2_MAX_BATCH];
    if (len < (int)GRX2_MIN_PAYLOAD || len > (int)GRX2_MAX_PAYLOAD)
        return GRX2_C_REJ_LENGTH;
    uint8_t head = payload[0], pos = 1;
    if (head & 0x80) {
        if (len < (int)(GRX2_MIN_PAYLOAD + GRX2_LONG_FIELDS))
            return GRX2_C_REJ_LENGTH;
        if ((payload[GRX2_COUNTER_BYTES] & 63u) != (head & 63u))
            return GRX2_C_REJ_FORMAT;
        pos = 1 + GRX2_LONG_FIELDS;
    }
    uint8_t body_len = (uint8_t)(len - pos - (int)GRX2_MAC_BYTES);
    if (head & 0x40) {
        int r = check_stop(payload + pos, body_len);
        return r == -1 ? GRX2_C_REJ_LENGTH : r == -2 ? GRX2_C_REJ_CODE : 0;
    }
    if (body_len > 8)
        return GRX2_C_REJ_LENGTH;
    return unpack_steps(payload + pos, body_len, codes) < 0 ? GRX2_C_REJ_CODE : 0;
}

int grx2_feed(grx2_t *s, uint8_t byte, uint32_t now_us)
{
    uint8_t payload[GRX2_MAX_PAYLOAD + 1];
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
        C(REJ_LENGTH)++;
        return GRX2_NO_FRAME;
    }
    int len = cobs_decode(s->buf, n, payload);
    if (len < 0) {
        C(REJ_COBS)++;
        return GRX2_NO_FRAME;
    }
    int bad = check_payload(payload, len);
    if (bad) {
        s->c[bad]++;
        return GRX2_NO_FRAME;
    }
    C(WELLFORMED)++;
    return on_frame(s, payload, len, now_us);
}

/* The next step due: received steps first, then the stop sequence, then the final hold. */
static uint8_t next_step(grx2_t *s, int64_t *counter, int16_t *index, uint8_t *reason)
{
    uint8_t code;
    if (s->q_len) {
        code = s->q_code[s->q_head];
        uint64_t last = s->next_ctr - 1; /* the newest accepted counter: at or after this one */
        *counter = (int64_t)(last - (uint32_t)((uint32_t)last - s->q_counter[s->q_head]));
        *index = s->q_index[s->q_head];
        *reason = GRX2_STEP;
        s->q_head = (uint16_t)((s->q_head + 1) % GRX2_MAX_QUEUE);
        s->q_len--;
    } else if (s->play_run < s->play_n) {
        code = s->play_runs[2 * s->play_run];
        *counter = (int64_t)s->play_counter;
        *index = (int16_t)s->play_index++;
        *reason = GRX2_STOP;
        if (++s->play_k == s->play_runs[2 * s->play_run + 1]) {
            s->play_run++;
            s->play_k = 0;
        }
    } else {
        s->hold_pending = 0;
        code = GRX2_HOLD_CODE;
        *counter = -1;
        *index = 0;
        *reason = GRX2_WATCHDOG;
    }
    return code;
}

static int play(grx2_t *s, uint32_t now_us, grx2_applied_t *out, int n, int max_out)
{
    while (n < max_out && pending(s) && (int32_t)(now_us - s->next_due_us) >= 0) {
        int64_t counter;
        int16_t index;
        uint8_t reason, code = next_step(s, &counter, &index, &reason);
        int8_t d[4];
        unpack(code, d);
        if (reason == GRX2_STOP)
            C(STOP_STEPS)++;
        if (reason == GRX2_WATCHDOG) {
            hold(d);
        } else {
            for (int i = 0; i < 4; i++) {
                if (s->prev[i] * d[i] < 0) {
                    C(REFUSED_REVERSAL)++;
                    hold(d);
                    reason = GRX2_REVERSAL;
                    break;
                }
            }
        }
        if (reason != GRX2_WATCHDOG)
            C(STEPS)++;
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
        s->next_due_us += (s->last_batch && s->q_len >= s->last_batch) ? s->cfg.catchup_period_us
                                                                        : s->cfg.period_us;
    }
    return n;
}

int grx2_tick(grx2_t *s, uint32_t now_us, grx2_applied_t *out, int max_out)
{
    /* The last step's time only bounds the next one (never sooner than the fast period after
     * it): forgotten after a second, so that an idle hour cannot make it look recent through
     * the 32-bit wrap (differences are taken modulo 2^32; ticks come every millisecond). */
    if (s->have_last_exec && (uint32_t)(now_us - s->last_exec_us) > 1000000u)
        s->have_last_exec = 0;
    int n = play(s, now_us, out, 0, max_out);
    if (s->link_alive && (uint32_t)(now_us - s->last_valid_us) > s->cfg.watchdog_us) {
        C(WATCHDOG_TRIPS)++;
        lose_link(s, now_us);
    } else if (s->have_step_rx && !pending(s) &&
               (uint32_t)(now_us - s->last_step_rx_us) > s->cfg.watchdog_us) {
        s->have_step_rx = 0;
        if (s->stop_n && stop_fresh(s)) {
            trigger_stop(s, now_us);
            s->state = GRX2_STOPPING;
        } else {
            s->stop_n = 0; /* stale: forgotten, so it can never look fresh again */
        }
    }
    n = play(s, now_us, out, n, max_out);
    if (s->state == GRX2_STOPPING && !pending(s))
        s->state = s->link_alive ? GRX2_RUNNING : GRX2_HOLDING;
    return n;
}

/* The time left until `deadline` (0 when reached); `*best` keeps the smallest. */
static void until(uint32_t now_us, uint32_t deadline, uint32_t *best)
{
    int32_t d = (int32_t)(deadline - now_us);
    uint32_t left = d > 0 ? (uint32_t)d : 0;
    if (left < *best)
        *best = left;
}

uint32_t grx2_idle_us(const grx2_t *s, uint32_t now_us)
{
    uint32_t best = 0x7FFFFFFFu;
    if (s->link_alive)
        until(now_us, s->last_valid_us + s->cfg.watchdog_us + 1, &best);
    if (s->have_step_rx)
        until(now_us, s->last_step_rx_us + s->cfg.watchdog_us + 1, &best);
    if (pending(s))
        until(now_us, s->next_due_us, &best);
    if (s->have_last_exec)
        until(now_us, s->last_exec_us + 1000001u, &best);
    return best;
}

void grx2_counters(const grx2_t *s, uint64_t out[GRX2_N_COUNTERS])
{
    for (int i = 0; i < GRX2_N_COUNTERS; i++)
        out[i] = s->c[i];
}
