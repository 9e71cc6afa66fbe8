/* Host benchmark of the v2 receiver's costs (not part of the firmware): prints the time and
 * the cycles of one frame MAC (grx2_mac: one BLAKE2s compression) and of receiving one frame
 * (grx2_feed over its bytes: framing + checks + MAC, playout), averaged over many frames. Times are
 * process CPU time; the TSC cycles are wall time (inflated when the machine is loaded).
 * Built and run by bench/bench_radio.py: cc -O2 bench_rx2.c glory_rx2.c grx2_blake2s.c -o bench_rx2
 * The frames' counters are their send time (argv[1]: 1613 us per byte from 0); the hardware
 * interface here is a RAM "EEPROM" and an RTC that reads the same time. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "glory_rx2.h"

#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
static unsigned long long cycles(void) { return __rdtsc(); }
#else
static unsigned long long cycles(void) { return 0; }
#endif

static uint64_t world_us, stored;
static int nv_write(void *ctx, uint64_t v)
{
    (void)ctx;
    stored = v;
    return 0;
}
static int clock_read(void *ctx, uint64_t *t)
{
    (void)ctx;
    *t = world_us;
    return 0;
}
static int clock_write(void *ctx, uint64_t t)
{
    (void)ctx;
    world_us = t;
    return 0;
}

/* CPU time of this process: the time it was descheduled on a loaded machine is not counted. */
static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    /* argv[1]: a file of wire bytes (frames), to time grx2_feed on real frames (argv[2]). */
    static uint8_t wire[1 << 22];
    size_t wire_len = 0;
    grx2_t s;
    uint8_t key[16] = {0}, body[8] = {1, 2, 3, 4, 5, 6, 7, 8}, tag[4];
    const int n = 200000;
    const grx2_config_t cfg = {300000, 10000, 7500, 1000000, 256, 20, 500000, 10000000, 2000000,
                               5, 2500000, 250, 1000000, 0};
    const grx2_hw_t hw = {nv_write, clock_read, clock_write, NULL};
    grx2_init(&s, key, &cfg, 0, &hw, 0);
    double t0 = now_s();
    unsigned long long c0 = cycles();
    for (int i = 0; i < n; i++) {
        body[0] = (uint8_t)i;
        grx2_mac(&s, (uint64_t)i, (uint8_t)(i & 63), NULL, body, 3, tag);
        key[i & 15] ^= tag[0]; /* keep the result live */
    }
    unsigned long long c1 = cycles();
    double t1 = now_s();
    printf("mac_ns %.1f\nmac_tsc_cycles %.0f\n", (t1 - t0) / n * 1e9, (double)(c1 - c0) / n);
    if (argc > 2) {
        /* argv[2]: the key of the frames in argv[1], 32 hex digits. */
        for (int i = 0; i < 16; i++) {
            unsigned v = 0;
            sscanf(argv[2] + 2 * i, "%2x", &v);
            key[i] = (uint8_t)v;
        }
        FILE *f = fopen(argv[1], "rb");
        if (f) {
            wire_len = fread(wire, 1, sizeof wire, f);
            fclose(f);
        }
        uint32_t frames = 0;
        for (size_t i = 0; i < wire_len; i++)
            frames += wire[i] == 0;
        grx2_init(&s, key, &cfg, 0, &hw, 0);
        grx2_applied_t out[64];
        t0 = now_s();
        c0 = cycles();
        for (size_t i = 0; i < wire_len; i++) {
            world_us = i * 1613u + 2000u;
            grx2_feed(&s, wire[i], (uint32_t)(i * 1613u));
            if (wire[i] == 0)
                grx2_tick(&s, (uint32_t)(i * 1613u), out, 64);
        }
        c1 = cycles();
        t1 = now_s();
        printf("frame_ns %.1f\nframe_tsc_cycles %.0f\nframes %u\n", (t1 - t0) / frames * 1e9,
               (double)(c1 - c0) / frames, frames);
    }
    return 0;
}
