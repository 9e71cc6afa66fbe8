/*
 * Glory radio protocol v2: receiver for the on-board microcontroller (C99, no allocation).
 *
 * A line-by-line port of glory_radio.protocol_v2.StreamDecoderV2 and glory_radio.mcu_v2.McuV2,
 * with keyed BLAKE2s (RFC 7693) for the 32-bit MAC. The test
 * glory_radio/test/test_firmware_c.py compiles it, checks BLAKE2s against the RFC 7693 and
 * BLAKE2 KAT vectors, and checks that it executes exactly the steps of the Python reference on
 * the same noisy, forged and replayed byte streams. Specification: docs/radio_protocol.md,
 * part II.
 *
 * Usage: grx2_init() once at power-up with the key and the counter reservation read from
 * EEPROM; grx2_feed() for every received byte; grx2_tick() every millisecond or so (step
 * clock and watchdog), which writes the steps to execute now. Before a frame is accepted whose
 * counter reaches the stored reservation, the receiver calls nv_write(ctx, value), which must
 * store `value` durably (EEPROM) before returning. Time is a free-running microsecond counter
 * (differences are taken modulo 2^32, so it may wrap after 71 minutes).
 */
#ifndef GLORY_RX2_H
#define GLORY_RX2_H

#include <stddef.h>
#include <stdint.h>

#define GRX2_VERSION 2u
#define GRX2_MAC_BYTES 4u
#define GRX2_MIN_PAYLOAD 5u
#define GRX2_MAX_PAYLOAD 25u
#define GRX2_MAX_BATCH 10u
#define GRX2_MAX_RUNS 8u
#define GRX2_MAX_STOP_STEPS 500u
#define GRX2_MAX_QUEUE 64u
#define GRX2_HOLD_CODE 40u

enum grx2_reason { GRX2_STEP = 0, GRX2_REVERSAL = 2, GRX2_WATCHDOG = 3, GRX2_STOP = 4 };
enum grx2_state { GRX2_WAITING = 0, GRX2_RUNNING = 1, GRX2_HOLDING = 2, GRX2_STOPPING = 3 };
enum grx2_outcome {
    GRX2_ACCEPTED = 0, GRX2_MAC_FAIL = 1, GRX2_STALE = 2, GRX2_BOOT_GAP = 3, GRX2_UNSYNCED = 4,
    GRX2_NO_FRAME = 255
};

typedef struct {
    int8_t directions[4]; /* spoke 1..4: -1, 0, 1 */
    int64_t counter;      /* frame counter, -1 for the final hold */
    int16_t index;        /* step index in its frame */
    uint8_t reason;       /* enum grx2_reason */
    uint32_t t_us;        /* scheduled execution time */
} grx2_applied_t;

/* BLAKE2s (RFC 7693), general, for the self-tests; the receiver uses grx2_mac(). */
typedef struct {
    uint8_t b[64];
    uint32_t h[8];
    uint32_t t[2];
    size_t c;
    size_t outlen;
} grx2_blake2s_t;
int grx2_blake2s_init(grx2_blake2s_t *ctx, size_t outlen, const void *key, size_t keylen);
void grx2_blake2s_update(grx2_blake2s_t *ctx, const void *in, size_t inlen);
void grx2_blake2s_final(grx2_blake2s_t *ctx, void *out);
int grx2_blake2s(void *out, size_t outlen, const void *key, size_t keylen, const void *in,
                 size_t inlen);

typedef struct {
    /* options */
    uint32_t watchdog_us, period_us, catchup_period_us, stop_max_age_us, reserve;
    uint16_t playout_depth;
    /* the key: BLAKE2s state after the key block (one compression per MAC) */
    uint32_t hk[8];
    /* decoder */
    uint8_t buf[GRX2_MAX_PAYLOAD + 1];
    uint16_t n;
    /* counters and sync */
    uint64_t next_ctr;     /* the lowest counter still acceptable (last accepted + 1) */
    uint64_t reserved;     /* counters below this are covered by the stored reservation */
    uint64_t boot_floor;
    uint8_t accepted_since_boot, synced, link_alive, state, have_last_exec, have_step_rx;
    uint32_t last_valid_us, last_step_rx_us, next_due_us, last_exec_us;
    /* playout queue: code, counter, index */
    uint8_t q_code[GRX2_MAX_QUEUE];
    uint32_t q_counter[GRX2_MAX_QUEUE];
    uint8_t q_index[GRX2_MAX_QUEUE];
    uint16_t q_head, q_len;
    uint8_t last_batch;
    /* stop sequence: stored runs and the one being played */
    uint8_t stop_runs[2 * GRX2_MAX_RUNS], stop_n;
    uint32_t stop_counter, stop_rx_us;
    uint8_t play_runs[2 * GRX2_MAX_RUNS], play_n, play_run, play_k;
    uint16_t play_index;
    uint32_t play_counter;
    uint8_t hold_pending;
    int8_t prev[4];
    /* storage */
    void (*nv_write)(void *ctx, uint64_t value);
    void *nv_ctx;
    /* counters, in the order of grx2_counters() */
    uint32_t frames_wellformed, rejected_length, rejected_cobs, rejected_format, rejected_code;
    uint32_t frames_ok, mac_fail, stale_counter, boot_gap, unsynced, lost_frames, counter_jumps;
    uint32_t steps, heartbeats, stop_frames, stop_run_count, stop_steps, refused_reversal;
    uint32_t watchdog_trips, playout_overflow, dropped_on_watchdog, nv_writes;
} grx2_t;

#define GRX2_N_COUNTERS 22

/* nv_floor: the reservation read from EEPROM at power-up (0 when blank). */
void grx2_init(grx2_t *s, const uint8_t key[16], uint32_t watchdog_us, uint32_t period_us,
               uint32_t catchup_period_us, uint32_t stop_max_age_us, uint32_t reserve, uint16_t playout_depth,
               uint64_t nv_floor, void (*nv_write)(void *, uint64_t), void *nv_ctx,
               uint32_t now_us);
/* One received byte; returns the outcome of the frame it completed (or GRX2_NO_FRAME). */
int grx2_feed(grx2_t *s, uint8_t byte, uint32_t now_us);
/* Steps due at now_us (at most max_out; call again while it returns max_out). */
int grx2_tick(grx2_t *s, uint32_t now_us, grx2_applied_t *out, int max_out);
void grx2_mac(const grx2_t *s, uint32_t counter, uint8_t head, const uint8_t *body,
              uint8_t body_len, uint8_t tag[GRX2_MAC_BYTES]);
void grx2_counters(const grx2_t *s, uint32_t out[GRX2_N_COUNTERS]);

#endif
