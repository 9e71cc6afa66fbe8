/* Glory robot firmware for the ATmega328P at 16 MHz: the protocol v2 receiver (glory_rx2.c)
 * on the radio's UART, driving the four steppers (docs/real_robot.md, docs/radio_protocol.md).
 *
 * - UART receive interrupt -> a 64-byte ring (with the time of every frame delimiter) ->
 *   grx2_feed in the main loop.
 * - Timer1 (16 MHz / 8) is the step clock: a 32-bit microsecond counter (grx2's now_us), the
 *   1 ms ticks (compare B: grx2_tick at each whole millisecond, the LED, the background work,
 *   in time order with the frames) and the step edges
 *   (compare A): every step the receiver schedules at t_us is output at t_us + STEP_DELAY_US,
 *   DIR set DIR_SETUP_US before the rising STEP edge, STEP high for STEP_HIGH_US.
 * - Timer0 counts the DS3231's 32.768 kHz output on T0: the robot's clock (grx2's
 *   clock_read), microseconds since 1970 from the DS3231's time read at power-up.
 * - EEPROM: the counter reservation ring (nvring.c) and the link key.
 * - The status LED (docs/real_robot.md, "Status LED").
 * No dynamic allocation; the stack is painted at start (.init3) for the simulator to measure.
 */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <util/atomic.h>

#include "board.h"
#include "config.h"
#include "ds3231.h"
#include "glory_rx2.h"
#include "nvring.h"

/* ------------------------------------------------------------------ stack paint */

extern uint8_t _end;
void paint_stack(void) __attribute__((naked, used, section(".init3")));
void paint_stack(void)
{
    for (uint8_t *p = &_end; p < (uint8_t *)SP - 1; p++)
        *p = 0xC5;
}

/* ------------------------------------------------------------------ step clock (Timer1) */

static volatile uint32_t t1_ovf;
static volatile uint8_t ticks_due; /* 1 ms ticks not yet run (at TICK_US multiples) */

ISR(TIMER1_OVF_vect) { t1_ovf++; }

ISR(TIMER1_COMPB_vect)
{
    OCR1B += (uint16_t)(2 * TICK_US);
    if (ticks_due < 255)
        ticks_due++;
}

/* The step clock [us], wrapping at 2^32 (71.6 min). */
static uint32_t now_last;
volatile uint16_t clock_glitches;

/* The step clock [us], wrapping at 2^32 (71.6 min). Never backwards: simavr 1.6 lets TCNT1
 * read as 0 a few cycles before it raises TOV1 (real parts set both at once), which would read
 * 32.768 ms in the past; such a reading is replaced by the last one (counted). */
static uint32_t now_us(void)
{
    uint8_t sreg = SREG;
    cli();
    uint16_t c = TCNT1;
    uint32_t o = t1_ovf;
    if ((TIFR1 & _BV(TOV1)) && c < 0x8000u)
        o++;
    uint32_t r = (o << 15) + (c >> 1);
    if ((int32_t)(r - now_last) < 0) {
        r = now_last;
        clock_glitches++;
    } else {
        now_last = r;
    }
    SREG = sreg;
    return r;
}

/* ------------------------------------------------------------------ step output */

typedef struct {
    uint32_t t_us; /* rising edge */
    uint8_t step;  /* STEP bits of the motors that move */
    uint8_t dir;   /* DIR bits of those motors (the others keep theirs) */
} step_ev_t;

#define SQ_LEN 8u
static volatile step_ev_t sq[SQ_LEN];
static volatile uint8_t sq_head, sq_len, out_high;
static volatile uint32_t out_t; /* the next edge (rise: DIR_SETUP_US before it) */
volatile uint16_t steps_late, sq_overflow;

/* Interrupt at t_us (compare A). A stale match flag only makes the interrupt come early, and
 * it checks the time; TIFR1 is not written: simavr 1.6 clears every pending flag of the timer
 * on such a write (the tick's and the overflow's too), real parts only the bits written 1. */
static void arm(uint32_t t_us)
{
    OCR1A = (uint16_t)(t_us << 1);
    TIMSK1 |= _BV(OCIE1A);
    if ((int32_t)(now_us() - t_us) >= 0 && !(TIFR1 & _BV(OCF1A))) {
        OCR1A = (uint16_t)(TCNT1 + 4); /* already due: at once */
        steps_late++;
    }
}

static uint32_t last_rise;
static uint8_t have_rise;

/* The next step's rising edge: at its time, but never sooner than the catch-up period after the
 * previous one (steps that come late, after a frame waited for an EEPROM write, go out at the
 * fastest rate the receiver ever schedules, never in a burst a motor cannot follow). */
static void arm_next(void)
{
    if (!sq_len) {
        TIMSK1 &= (uint8_t)~_BV(OCIE1A);
        return;
    }
    out_high = 0;
    out_t = sq[sq_head].t_us;
    if (have_rise && (int32_t)(out_t - (last_rise + CFG_CATCHUP_US)) < 0)
        out_t = last_rise + CFG_CATCHUP_US;
    arm(out_t - DIR_SETUP_US);
}

ISR(TIMER1_COMPA_vect)
{
    uint32_t t = out_t;
    if (!out_high) {
        if ((int32_t)(now_us() - (t - DIR_SETUP_US)) < -4)
            return; /* a match of an earlier wrap: the edge is still ahead */
        const volatile step_ev_t *e = &sq[sq_head];
        uint8_t moving = e->step;
        DIR_PORT = (uint8_t)((DIR_PORT & ~moving) | (e->dir & moving));
        uint32_t now;
        while ((int32_t)((now = now_us()) - t) < 0) {
        }
        STEP_PORT |= moving;
        last_rise = (int32_t)(now - t) > 100 ? now : t; /* late: space from the real edge */
        have_rise = 1;
        out_high = 1;
        out_t = now + STEP_HIGH_US;
        arm(out_t);
        return;
    }
    if ((int32_t)(now_us() - t) < -4)
        return;
    STEP_PORT &= (uint8_t)~STEP_MASK;
    sq_head = (uint8_t)((sq_head + 1) % SQ_LEN);
    sq_len--;
    arm_next();
}

static void push_step(const grx2_applied_t *a)
{
    step_ev_t e = {a->t_us + STEP_DELAY_US, 0, 0};
    for (uint8_t i = 0; i < 4; i++) {
        if (a->directions[i]) {
            e.step |= (uint8_t)(1u << i);
            if (a->directions[i] > 0)
                e.dir |= (uint8_t)(1u << i);
        }
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (sq_len == SQ_LEN) {
            sq_overflow++;
        } else {
            uint8_t k = (uint8_t)((sq_head + sq_len) % SQ_LEN);
            sq[k].t_us = e.t_us;
            sq[k].step = e.step;
            sq[k].dir = e.dir;
            if (sq_len++ == 0)
                arm_next();
        }
    }
}

/* ------------------------------------------------------------------ UART ring */

#define RX_LEN 64u
#define RXT_LEN 8u
static volatile uint8_t rx_buf[RX_LEN], rx_head, rx_tail;
static volatile uint32_t rx_time[RXT_LEN];
static volatile uint8_t rxt_head, rxt_tail;
volatile uint16_t rx_dropped, rx_errors;

ISR(USART_RX_vect)
{
    uint8_t st = UCSR0A, b = UDR0, h = rx_head, next = (uint8_t)((h + 1) % RX_LEN);
    if (st & (_BV(FE0) | _BV(DOR0)))
        rx_errors++;
    if (next == rx_tail) {
        rx_dropped++;
        return;
    }
    if (b == 0) {
        uint8_t th = rxt_head, tn = (uint8_t)((th + 1) % RXT_LEN);
        if (tn == rxt_tail) {
            rx_dropped++; /* no room for its time: dropped (the frames around it are lost) */
            return;
        }
        rx_time[th] = now_us();
        rxt_head = tn;
    }
    rx_buf[h] = b;
    rx_head = next;
}

/* ------------------------------------------------------------------ the robot's clock */

static volatile uint32_t t0_ovf;
static uint64_t clk_base_us; /* the robot's clock when Timer0's count was 0 */
static uint8_t clk_ok;       /* the DS3231 had its time at power-up */
static uint8_t rtc_pending;  /* a correction to write to the DS3231 at the next second */
static uint64_t rtc_at_us;
static uint32_t rtc_secs;
volatile uint16_t rtc_write_fail;

ISR(TIMER0_OVF_vect) { t0_ovf++; }

/* 32.768 kHz ticks since the clock was synchronised, 64 bits (32 would wrap after 36 hours),
 * never backwards (as now_us). */
static uint64_t t0_last;
static uint64_t t0_ticks(void)
{
    uint8_t sreg = SREG;
    cli();
    uint8_t c = TCNT0;
    uint32_t o = t0_ovf;
    if ((TIFR0 & _BV(TOV0)) && c < 0x80)
        o++;
    uint64_t r = (uint64_t)o << 8 | c;
    if (r < t0_last)
        r = t0_last;
    else
        t0_last = r;
    SREG = sreg;
    return r;
}

static uint64_t robot_clock_us(void) { return clk_base_us + ((t0_ticks() * 15625u) >> 9); }

static int hw_clock_read(void *ctx, uint64_t *t)
{
    (void)ctx;
    if (!clk_ok)
        return 1;
    *t = robot_clock_us();
    return 0;
}

/* The new time holds at once (in RAM); the DS3231 gets it at the next whole second, when
 * writing its seconds register restarts its second in phase with this clock. */
static int hw_clock_write(void *ctx, uint64_t t)
{
    (void)ctx;
    clk_base_us = t - ((t0_ticks() * 15625u) >> 9);
    rtc_secs = (uint32_t)(t / 1000000u) + 1;
    rtc_at_us = (uint64_t)rtc_secs * 1000000u;
    rtc_pending = 1;
    return 0;
}

static void rtc_background(void)
{
    if (!rtc_pending || robot_clock_us() < rtc_at_us)
        return;
    rtc_pending = 0;
    if (ds3231_write(rtc_secs))
        rtc_write_fail++;
}

/* Power-up: read the DS3231 and start the clock at its next second (polled: within 1 s). */
static void clock_start(void)
{
    uint32_t s0, s;
    uint8_t osf;
    TCCR0A = 0;
    TCCR0B = _BV(CS02) | _BV(CS01) | _BV(CS00); /* T0 pin, rising edge */
    TIMSK0 = _BV(TOIE0);
    if (ds3231_read(&s0, &osf) || osf)
        return; /* no bus, or it lost time: no frame is fresh (no_clock) until it is set */
    for (uint16_t i = 0; i < 10000; i++) { /* ~12 ms per poll at most */
        if (ds3231_read(&s, &osf))
            return;
        if (s != s0) {
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
            {
                TCNT0 = 0;
                TIFR0 = _BV(TOV0);
                t0_ovf = 0;
                t0_last = 0;
            }
            clk_base_us = (uint64_t)s * 1000000u;
            clk_ok = 1;
            return;
        }
    }
}

/* ------------------------------------------------------------------ EEPROM: the receiver's store */

static grx2_t rx;
GRX2_COUNT_T *volatile rx_counters = rx.c; /* for the simulator: the receiver's counters */
uint8_t glory_state;                /* for the simulator: 0 ok, 1 no key, 2 init failed */

/* How far ahead the reservation is kept: above the receiver's counter and the robot's clock
 * by one reserve plus a margin, written two reserves ahead (one cell write per reserve). A
 * stored value thus leads a time the robot reached by at most 2 reserves + the margin, and
 * its clock by max_frame_age more: the receiver's clock floor after a power cycle is the
 * stored value minus NV_LEAD (config.h), never ahead of the base station. */
static uint64_t nv_base(void)
{
    uint64_t base = rx.next_ctr, t;
    if (clk_ok && hw_clock_read(0, &t) == 0 && t / GRX2_TICK_US > base)
        base = t / GRX2_TICK_US;
    return base;
}

static uint64_t nv_base_fast; /* nv_base() at the last tick (the division is slow) */

static int hw_nv_write(void *ctx, uint64_t v)
{
    (void)ctx;
    return nv_require(v, nv_base_fast + 2 * CFG_COUNTER_RESERVE + NV_MARGIN);
}

static void nv_background(uint64_t base)
{
    if (!nv_busy() && nv_durable() < base + CFG_COUNTER_RESERVE + NV_MARGIN)
        nv_start(base + 2 * CFG_COUNTER_RESERVE + NV_MARGIN);
}

/* ------------------------------------------------------------------ status LED */

static uint16_t led_ms;
static GRX2_COUNT_T led_refused;
static uint8_t led_flicker;

static void led_update(void)
{
    uint8_t on;
    led_ms = (uint16_t)((led_ms + 1) & 1023); /* a 1.024 s cycle */
    const GRX2_COUNT_T *c = rx_counters;
    GRX2_COUNT_T refused = c[GRX2_C_MAC_FAIL] + c[GRX2_C_STALE_COUNTER] + c[GRX2_C_STALE_TIME] +
                       c[GRX2_C_AHEAD_TIME];
    if (refused != led_refused) {
        led_refused = refused;
        led_flicker = 50;
    }
    if (glory_state || !clk_ok || rx.exhausted || c[GRX2_C_NV_FAIL] || nv_verify_fail)
        on = (led_ms >> 6) & 1; /* 8 Hz: cannot work (see docs/real_robot.md) */
    else if (rx.state == GRX2_RUNNING)
        on = 1;
    else if (rx.state == GRX2_WAITING)
        on = led_ms < 50; /* a 50 ms blink per second: alive, nothing heard yet */
    else
        on = led_ms < 512; /* 1 Hz: link lost, holding (after the stop sequence) */
    if (led_flicker) {
        led_flicker--;
        on = !on;
    }
    if (on)
        PORTB |= _BV(LED_BIT);
    else
        PORTB &= (uint8_t)~_BV(LED_BIT);
}

/* ------------------------------------------------------------------ main */

/* NV_LEAD: config.h */
static const __flash grx2_config_t CFG = {
    CFG_WATCHDOG_US, CFG_PERIOD_US,        CFG_CATCHUP_US,      CFG_STOP_MAX_AGE_US,
    CFG_COUNTER_RESERVE, CFG_PLAYOUT_DEPTH, CFG_MAX_FRAME_AGE_US, CFG_MAX_CLOCK_LEAD_US,
    CFG_MAX_PULLBACK_US, CFG_DRIFT_PPM,     CFG_SYNC_TIMEOUT_US, CFG_MAX_LOSS_PERMILLE,
    CFG_LOSS_WINDOW_US,  NV_LEAD};

static void board_init(void)
{
    STEP_DDR |= STEP_MASK | _BV(LED_BIT) | _BV(PROF_MAC);
    DIR_DDR |= DIR_MASK;
    DDRD |= _BV(EN_BIT) | _BV(PROF_READY) | _BV(PROF_FRAME);
    PORTD |= _BV(EN_BIT); /* drivers off until the receiver runs */
    TCCR1A = 0;
    TCCR1B = _BV(CS11); /* 2 MHz */
    OCR1B = (uint16_t)(2 * TICK_US);
    TIMSK1 = _BV(TOIE1) | _BV(OCIE1B);
    ds3231_init();
    set_sleep_mode(SLEEP_MODE_IDLE);
}

/* Power-up: the clock, the key, the reservation, the receiver (in its own frame: the key and
 * the settings are off the stack once it returns). */
static void __attribute__((noinline)) start(void)
{
    uint8_t key[16];
    grx2_config_t cfg = CFG;
    clock_start();
    eeprom_read_block(key, (const void *)EE_KEY_ADDR, sizeof key);
    uint8_t ones = 0xFF, zeros = 0;
    for (uint8_t i = 0; i < 16; i++) {
        ones &= key[i];
        zeros |= key[i];
    }
    uint64_t floor = nv_load();
    const grx2_hw_t hw = {hw_nv_write, hw_clock_read, hw_clock_write, 0};
    if (ones == 0xFF || zeros == 0) {
        glory_state = 1; /* no key provisioned: nothing is accepted */
        rx.exhausted = 1;
    } else {
        /* The reservation ahead of the clock before the radio is heard: no frame waits. */
        nv_base_fast = floor;
        if (clk_ok) {
            uint64_t t = robot_clock_us() / GRX2_TICK_US;
            if (t > nv_base_fast)
                nv_base_fast = t;
        }
        nv_require(nv_base_fast + 2 * CFG_COUNTER_RESERVE + NV_MARGIN, 0);
        if (grx2_init(&rx, key, &cfg, floor, &hw, now_us()))
            glory_state = 2;
    }
    for (volatile uint8_t *p = key; p < key + sizeof key;)
        *p++ = 0; /* the key's bytes off the stack (the receiver keeps only its BLAKE2s state) */
}

int main(void)
{
    static grx2_applied_t out[4];
    uint32_t tick_at = 0; /* grx2_tick has nothing to do before this (grx2_idle_us) */
    uint8_t fed = 1;      /* a frame came since the last grx2_tick */
    board_init();
    sei();
    start();
    PORTD &= (uint8_t)~_BV(EN_BIT);
    PORTD |= _BV(PROF_READY);
    UBRR0 = UART_UBRR;
    UCSR0A = 0;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(RXCIE0);
    /* The ticks run at the step clock's whole milliseconds, each with its own time, and in
     * order with the frames by their delimiters' times: the receiver sees the times the
     * Python model sees, however late the loop gets to them. */
    uint32_t tick_us;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        ticks_due = 0;
        tick_us = (now_us() / TICK_US + 1) * TICK_US;
    }
    for (;;) {
        /* The received bytes, up to the end of one frame; a frame whose delimiter came at or
         * after the oldest due tick waits for that tick. */
        while (rx_tail != rx_head) {
            uint8_t b = rx_buf[rx_tail];
            if (b == 0 && ticks_due && (int32_t)(rx_time[rxt_tail] - tick_us) >= 0)
                break;
            rx_tail = (uint8_t)((rx_tail + 1) % RX_LEN);
            if (b) {
                grx2_feed(&rx, b, 0);
                continue;
            }
            uint32_t t = rx_time[rxt_tail];
            rxt_tail = (uint8_t)((rxt_tail + 1) % RXT_LEN);
            PORTD |= _BV(PROF_FRAME);
            grx2_feed(&rx, 0, t);
            PORTD &= (uint8_t)~_BV(PROF_FRAME);
            fed = 1;
            break;
        }
        if (ticks_due) {
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { ticks_due--; }
            uint32_t now = tick_us;
            tick_us += TICK_US;
            /* grx2_tick only when it has something to do (a frame may have changed that) */
            if (fed || (int32_t)(now - tick_at) >= 0) {
                int n;
                do {
                    n = grx2_tick(&rx, now, out, 4);
                    for (int i = 0; i < n; i++)
                        push_step(&out[i]);
                } while (n == 4);
                tick_at = now + grx2_idle_us(&rx, now);
                fed = 0;
            }
            led_update();
            if (!glory_state && (uint8_t)led_ms % 128 == 0) { /* every 128 ms */
                nv_base_fast = nv_base();
                nv_background(nv_base_fast);
            }
            rtc_background();
        }
        cli();
        if (rx_tail == rx_head && !ticks_due) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
