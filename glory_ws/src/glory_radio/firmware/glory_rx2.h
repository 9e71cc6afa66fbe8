/*
 * Glory radio protocol v2: receiver for the on-board microcontroller (C99, no allocation).
 *
 * A line-by-line port of glory_radio.protocol_v2.StreamDecoderV2, glory_radio.mcu_v2.McuV2,
 * glory_radio.robot_clock.FreshnessJudge and glory_radio.loss.LossMonitor, with keyed BLAKE2s
 * (RFC 7693, grx2_blake2s.c) for the 32-bit MAC. test_firmware_c2.py compiles it, checks
 * BLAKE2s against the RFC 7693 and BLAKE2 KAT vectors, and checks that it executes exactly the
 * steps of the Python reference on the same noisy, forged, replayed, delayed and clock-stepped
 * byte streams. Specification: docs/radio_protocol.md, part I.
 *
 * Usage: grx2_init() once at power-up with the key, the options, the counter reservation read
 * from EEPROM and the hardware interface (grx2_hw_t, all three functions mandatory: init fails
 * without them); grx2_feed() for every received byte; grx2_tick() every millisecond or so (step
 * clock and watchdogs), which writes the steps to execute now.
 *
 * Two clocks. `now_us`, the step clock: a free-running 32-bit microsecond counter (it wraps
 * every 71.6 minutes; only differences below 35 minutes are taken, wrap-safe). The robot's
 * clock, read through hw.clock_read: microseconds since 1970-01-01 UTC, 64 bits, from the
 * battery-backed real-time clock (docs/radio_protocol.md, "Freshness": a DS3231; its time read
 * at power-up and kept to the microsecond by a timer clocked from its 32.768 kHz output, so it
 * drifts with the RTC's +-2 ppm, not the MCU's resonator). Frame freshness and the stop
 * sequence's age are judged on the robot's clock only.
 */
#ifndef GLORY_RX2_H
#define GLORY_RX2_H

#include <stddef.h>
#include <stdint.h>

/* Constant tables in flash on the AVR (its RAM is 2 KB; GNU C's __flash address space). */
#ifdef __AVR__
#define GRX2_FLASH __flash
#else
#define GRX2_FLASH
#endif
/* The counters' type: 64 bits; a build may narrow it (the AVR firmware: 32 bits, 140 bytes of
 * RAM; grx2_counters() widens them). */
#ifndef GRX2_COUNT_T
#define GRX2_COUNT_T uint64_t
#endif

#define GRX2_VERSION 2u
#define GRX2_MAC_BYTES 4u
#define GRX2_COUNTER_BYTES 5u
#define GRX2_FSEQ_BYTES 2u
#define GRX2_LONG_FIELDS 7u
#define GRX2_MIN_PAYLOAD 5u
#define GRX2_MAX_PAYLOAD 29u /* a long stop frame: head, 7, age, 8 runs, MAC */
#define GRX2_MAX_BATCH 10u
#define GRX2_MAX_RUNS 8u
#define GRX2_MAX_STOP_STEPS 500u
/* The playout queue's capacity (playout_depth is capped to it): a build may lower it (the AVR
 * firmware: 32, for its 2 KB of RAM); a power of two keeps the ring's modulo cheap. */
#ifndef GRX2_MAX_QUEUE
#define GRX2_MAX_QUEUE 64u
#endif
#define GRX2_HOLD_CODE 40u
#define GRX2_COUNTER_MAX 0xFFFFFFFFFFull /* 40 bits of 10 ms: until the year 2318 */
#define GRX2_COUNTER_TOP_WINDOW 65536u   /* this close to the top: exhausted (rekey) */
#define GRX2_TICK_US 10000u              /* one counter step: 10 ms of the base station's clock */
#define GRX2_JUMP_US 100000              /* a forward clock move above this is a clock jump */
#define GRX2_MAX_FRAME_RATE 100u         /* frames/s the link carries at most, with margin */

enum grx2_reason { GRX2_STEP = 0, GRX2_REVERSAL = 2, GRX2_WATCHDOG = 3, GRX2_STOP = 4 };
enum grx2_state { GRX2_WAITING = 0, GRX2_RUNNING = 1, GRX2_HOLDING = 2, GRX2_STOPPING = 3 };
enum grx2_outcome {
    GRX2_ACCEPTED = 0, GRX2_MAC_FAIL = 1, GRX2_STALE = 2, GRX2_BOOT_GAP = 3, GRX2_UNSYNCED = 4,
    GRX2_STALE_TIME = 5, GRX2_AHEAD_TIME = 6, GRX2_NO_CLOCK = 7, GRX2_NV_FAIL = 8,
    GRX2_EXHAUSTED = 9, GRX2_NO_FRAME = 255
};

typedef struct {
    int8_t directions[4]; /* spoke 1..4: -1, 0, 1 */
    int64_t counter;      /* frame counter, -1 for the final hold */
    int16_t index;        /* step index in its frame */
    uint8_t reason;       /* enum grx2_reason */
    uint32_t t_us;        /* scheduled execution time (step clock) */
} grx2_applied_t;

/* The hardware interface (issue 28's firmware implements it; every function returns 0 when it
 * succeeded). */
typedef struct {
    /* EEPROM: store the counter reservation durably before returning (a 40-bit value: 5 bytes
     * and their complement per cell, round robin over the cells). Nonzero: not stored, and the
     * frame that needed it is refused (nothing executes without its reservation). */
    int (*nv_write)(void *ctx, uint64_t reservation);
    /* RTC: the robot's clock in us since 1970 UTC; nonzero when the RTC lost time (the
     * DS3231's oscillator-stop flag: its battery failed), then no frame is fresh. */
    int (*clock_read)(void *ctx, uint64_t *clock_us);
    /* RTC: set the clock (forward to an authentic frame's time, or back within the drift
     * allowance; called when a correction reaches one tick, 10 ms). */
    int (*clock_write)(void *ctx, uint64_t clock_us);
    void *ctx;
} grx2_hw_t;

/* The options (McuV2Options), in integer units. */
typedef struct {
    uint32_t watchdog_us, period_us, catchup_period_us, stop_max_age_us;
    uint32_t reserve;          /* counter ticks per EEPROM reservation */
    uint16_t playout_depth;
    int64_t max_age_us;        /* max_frame_age */
    int64_t max_lead_us;       /* max_clock_lead */
    int64_t max_pullback_us;   /* max_clock_pullback */
    uint32_t drift_ppm;        /* clock_drift_ppm */
    uint32_t sync_timeout_us;
    uint32_t max_loss_permille;
    uint32_t loss_window_us;
    /* The most a stored reservation may lead the last counter the base station certainly
     * reached [ticks]; 0: `reserve` (a store that writes exactly counter + reserve, as
     * nvstore.EepromCounterStore). The robot's clock is never behind the stored value minus
     * this at power-up. The AVR firmware writes its reservations ahead (firmware/avr/nvring.h). */
    uint32_t nv_lead;
} grx2_config_t;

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
extern const GRX2_FLASH uint32_t GRX2_B2S_IV[8];
void grx2_b2s_compress(uint32_t h[8], const uint8_t b[64], uint32_t t0, uint32_t t1, int last);

/* The counters, in the order of grx2_counters() (names: test_firmware_c2.COUNTERS). */
enum {
    GRX2_C_WELLFORMED, GRX2_C_REJ_LENGTH, GRX2_C_REJ_COBS, GRX2_C_REJ_FORMAT, GRX2_C_REJ_CODE,
    GRX2_C_FRAMES_OK, GRX2_C_MAC_FAIL, GRX2_C_STALE_COUNTER, GRX2_C_BOOT_GAP, GRX2_C_UNSYNCED,
    GRX2_C_BEYOND_TOP, GRX2_C_EXHAUSTED, GRX2_C_NV_FAIL, GRX2_C_STEPS, GRX2_C_HEARTBEATS,
    GRX2_C_STOP_FRAMES, GRX2_C_STOP_RUNS, GRX2_C_STOP_STEPS, GRX2_C_REFUSED_REVERSAL,
    GRX2_C_WATCHDOG_TRIPS, GRX2_C_PLAYOUT_OVERFLOW, GRX2_C_DROPPED_ON_WATCHDOG,
    GRX2_C_DROPPED_ON_PROBATION, GRX2_C_NV_WRITES, GRX2_C_STALE_TIME, GRX2_C_AHEAD_TIME,
    GRX2_C_NO_CLOCK, GRX2_C_CLOCK_JUMPS, GRX2_C_CLOCK_FORWARD_US, GRX2_C_CLOCK_BACK_US,
    GRX2_C_RTC_WRITE_FAIL, GRX2_C_LOST_FRAMES, GRX2_C_LOSS_WINDOWS, GRX2_C_LOSS_TRIPS,
    GRX2_C_LOSS_RESETS, GRX2_N_COUNTERS
};

typedef struct {
    grx2_config_t cfg;
    grx2_hw_t hw;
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
    uint8_t exhausted, probation;
    uint32_t last_valid_us, last_step_rx_us, next_due_us, last_exec_us, last_long_rx_us;
    /* the robot's clock: corrections not yet written, and where the drift allowance starts */
    int64_t ram_us, ref_us, floor_us;
    /* the drift allowance's constants: its span (max_pullback / drift) and the age below
     * which it is 0 (10^6 / drift, rounded up): no 64-bit division per frame */
    int64_t pull_span_us;
    uint32_t allow_zero_us;
    uint8_t ref_valid; /* the clock has been read once (a simulated world may have no time yet) */
    /* loss monitor: the window's first long frame and the frames accepted since */
    uint8_t loss_anchor;
    uint16_t anchor_fseq;
    uint32_t anchor_us, loss_received;
    /* playout queue: code, counter (its low 32 bits: queued steps are from frames accepted
     * less than 2^32 ticks before the last one), index */
    uint8_t q_code[GRX2_MAX_QUEUE];
    uint32_t q_counter[GRX2_MAX_QUEUE];
    uint8_t q_index[GRX2_MAX_QUEUE];
    uint16_t q_head, q_len;
    uint8_t last_batch;
    /* stop sequence: stored runs (their frame's counter: its time; and the age the frame
     * states: ticks since the sequence was computed) and the one being played */
    uint8_t stop_runs[2 * GRX2_MAX_RUNS], stop_n, stop_age;
    uint64_t stop_counter, play_counter;
    uint8_t play_runs[2 * GRX2_MAX_RUNS], play_n, play_run, play_k;
    uint16_t play_index;
    uint8_t hold_pending;
    int8_t prev[4];
    GRX2_COUNT_T c[GRX2_N_COUNTERS];
} grx2_t;

/* nv_floor: the reservation read from EEPROM at power-up (0 when blank). Returns 0, or -1 when
 * a hardware function is missing (the receiver is then unusable: nothing is accepted). */
int grx2_init(grx2_t *s, const uint8_t key[16], const grx2_config_t *cfg, uint64_t nv_floor,
              const grx2_hw_t *hw, uint32_t now_us);
/* One received byte; returns the outcome of the frame it completed (or GRX2_NO_FRAME). */
int grx2_feed(grx2_t *s, uint8_t byte, uint32_t now_us);
/* Steps due at now_us (at most max_out; call again while it returns max_out). */
int grx2_tick(grx2_t *s, uint32_t now_us, grx2_applied_t *out, int max_out);
/* How long grx2_tick has nothing to do from now_us [us] (0: call it now): until the next due
 * step, a watchdog's deadline or the step clock's memory of the last step expires (McuV2's
 * next_event_us). A caller may skip its ticks until then and execute exactly the same. */
uint32_t grx2_idle_us(const grx2_t *s, uint32_t now_us);
void grx2_mac(const grx2_t *s, uint64_t counter, uint8_t head, const uint8_t *fseq,
              const uint8_t *body, uint8_t body_len, uint8_t tag[GRX2_MAC_BYTES]);
void grx2_counters(const grx2_t *s, uint64_t out[GRX2_N_COUNTERS]);

#endif
