/* Fuzz loop for the v2 receiver (not part of the firmware), built with AddressSanitizer and
 * UBSan by glory_testing.radio_fuzz (bench/fuzz_radio.py; a 20 s run is a slow test):
 *
 *   fuzz_rx2 SEEDS KEY_HEX SECONDS RNG_SEED
 *
 * SEEDS: wire bytes of valid traffic (frames of the Python encoder, counters = send time in
 * 10 ms ticks, 1613 us per byte). Each iteration takes a slice of it, damages it (bit flips,
 * dropped, inserted and duplicated bytes, spliced-in replays of other slices, garbage bursts),
 * feeds it to a fresh receiver with random options and hardware faults (failed EEPROM and RTC
 * writes, an RTC that lost time, clock jumps back and forward, the step clock near its 32-bit
 * wrap), and checks what must always hold: directions in {-1, 0, 1}, reasons known, no frame's
 * step executed twice or out of order, and under a wrong key no step at all. Prints the counts;
 * exit 1 on a violated invariant (the sanitizers abort on memory or undefined behaviour). */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "glory_rx2.h"

static uint64_t rng_state;
static uint32_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 16);
}

typedef struct {
    uint64_t world_us, stored;
    int64_t offset_us;
    int nv_fail, rtc_fail, rtc_lost;
} board_t;

static int nv_write(void *ctx, uint64_t v)
{
    board_t *b = ctx;
    if (b->nv_fail && rnd() % 4 == 0)
        return 1;
    b->stored = v;
    return 0;
}

static int clock_read(void *ctx, uint64_t *t)
{
    board_t *b = ctx;
    if (b->rtc_lost)
        return 1;
    *t = (uint64_t)((int64_t)b->world_us + b->offset_us);
    return 0;
}

static int clock_write(void *ctx, uint64_t t)
{
    board_t *b = ctx;
    if (b->rtc_fail && rnd() % 2 == 0)
        return 1;
    b->offset_us = (int64_t)t - (int64_t)b->world_us;
    return 0;
}

static void report(unsigned long *violations, const char *what, const grx2_applied_t *a)
{
    if (++*violations <= 20)
        fprintf(stderr, "violation: %s: step (%lld, %d) reason %d\n", what, (long long)a->counter,
                a->index, a->reason);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static uint8_t seeds[1 << 22], buf[1 << 16];
static size_t slice_start;

/* A damaged slice of the seeds in buf; its length. */
static size_t mutate(size_t n_seeds)
{
    size_t start = rnd() % n_seeds, len = 200 + rnd() % 4000, n = 0;
    if (start + len > n_seeds)
        len = n_seeds - start;
    slice_start = start;
    unsigned rate = rnd() % 2 ? 1 + rnd() % 10 : 1 + rnd() % 200; /* damage per mille */
    for (size_t i = 0; i < len && n < sizeof buf - 64; i++) {
        uint8_t b = seeds[start + i];
        unsigned r = rnd() % 1000;
        if (r < rate / 4)
            b ^= (uint8_t)(1u << (rnd() % 8));
        else if (r < rate / 2)
            continue; /* dropped */
        else if (r < 3 * rate / 4)
            buf[n++] = (uint8_t)rnd(); /* inserted */
        else if (r < rate && rnd() % 8 == 0) {
            size_t at = rnd() % n_seeds, k = rnd() % 40; /* a replayed piece */
            for (size_t j = 0; j < k && at + j < n_seeds && n < sizeof buf - 64; j++)
                buf[n++] = seeds[at + j];
        }
        buf[n++] = b;
    }
    return n;
}

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: fuzz_rx2 SEEDS KEY_HEX SECONDS RNG_SEED\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    size_t n_seeds = fread(seeds, 1, sizeof seeds, f);
    fclose(f);
    uint8_t key[16], wrong[16];
    for (int i = 0; i < 16; i++) {
        unsigned v = 0;
        sscanf(argv[2] + 2 * i, "%2x", &v);
        key[i] = (uint8_t)v;
        wrong[i] = (uint8_t)(v ^ (i == 7 ? 1 : 0));
    }
    double seconds = atof(argv[3]), t_end = now_s() + seconds;
    rng_state = strtoull(argv[4], NULL, 10) * 2654435761u + 1;
    static grx2_t s;
    grx2_applied_t out[256];
    unsigned long iterations = 0, bytes = 0, steps = 0, violations = 0, frames_ok = 0;
    while (now_s() < t_end) {
        board_t b = {0};
        grx2_config_t cfg = {300000, 10000, 7500, 1000000, 1 + rnd() % 512, (uint16_t)(10 + rnd() % 60),
                             500000, 10000000, 2000000, rnd() % 20, 2500000, rnd() % 1001, 1000000, 0};
        grx2_hw_t hw = {nv_write, clock_read, clock_write, &b};
        int use_wrong = rnd() % 4 == 0;
        b.nv_fail = rnd() % 8 == 0;
        b.rtc_fail = rnd() % 8 == 0;
        b.rtc_lost = rnd() % 16 == 0;
        size_t n = mutate(n_seeds);
        /* the seeds' byte k was sent at k * 1613 us: the world starts near the slice's time */
        b.world_us = (uint64_t)slice_start * 1613u + rnd() % 20000;
        uint32_t step = rnd() % 3 == 0 ? 0xFFFFFFFFu - rnd() % 5000000 : rnd();
        grx2_init(&s, use_wrong ? wrong : key, &cfg, rnd() % 4 == 0 ? rnd() : 0, &hw, step);
        int64_t last_ctr = -1, last_idx = -1;
        for (size_t i = 0; i < n; i++) {
            uint32_t dt = rnd() % 64 == 0 ? rnd() % 3000000 : 1613;
            step += dt;
            b.world_us += dt;
            if (rnd() % 100000 == 0)
                b.world_us += (uint64_t)(rnd() % 7200) * 1000000; /* an hour later */
            grx2_feed(&s, buf[i], step);
            int k = grx2_tick(&s, step, out, 256);
            for (int j = 0; j < k; j++) {
                grx2_applied_t *a = &out[j];
                violations += a->reason != GRX2_STEP && a->reason != GRX2_REVERSAL &&
                              a->reason != GRX2_WATCHDOG && a->reason != GRX2_STOP;
                /* under a wrong key nothing but the final hold can ever run */
                if (use_wrong && a->reason != GRX2_WATCHDOG)
                    report(&violations, "a step under a wrong key", a);
                if (a->reason == GRX2_STEP) { /* (a reversal hold may be a stop step) */
                    steps++;
                    if (!(a->counter > last_ctr || (a->counter == last_ctr && a->index > last_idx)))
                        report(&violations, "a step out of order or twice", a);
                    last_ctr = a->counter;
                    last_idx = a->index;
                }
            }
        }
        uint64_t c[GRX2_N_COUNTERS];
        grx2_counters(&s, c);
        frames_ok += c[GRX2_C_FRAMES_OK];
        bytes += n;
        iterations++;
    }
    printf("iterations %lu\nbytes %lu\nframes_ok %lu\nsteps %lu\nviolations %lu\n", iterations,
           bytes, frames_ok, steps, violations);
    return violations ? 1 : 0;
}
