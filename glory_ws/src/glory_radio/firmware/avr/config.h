/* Glory robot firmware (ATmega328P, 16 MHz): the receiver's settings and the board's timing.
 *
 * The receiver settings equal glory_radio.mcu_v2_options.McuV2Options' defaults (checked by
 * test_firmware_avr.py::test_the_firmware_settings_equal_the_python_defaults); a robot
 * with another step rate is built with `make firmware STEP_RATE=200` (-DGLORY_STEP_RATE). */
#ifndef GLORY_CONFIG_H
#define GLORY_CONFIG_H

#ifndef GLORY_STEP_RATE
#define GLORY_STEP_RATE 100 /* steps/s: the planner's (McuV2Options.step_rate) */
#endif

#define CFG_WATCHDOG_US 300000     /* watchdog_timeout */
#define CFG_STOP_MAX_AGE_US 1000000 /* stop_max_age */
#define CFG_COUNTER_RESERVE 256    /* counter_reserve [ticks] */
#define CFG_PLAYOUT_DEPTH 20       /* playout_depth */
#define CFG_MAX_FRAME_AGE_US 500000 /* max_frame_age */
#define CFG_MAX_CLOCK_LEAD_US 10000000 /* max_clock_lead */
#define CFG_MAX_PULLBACK_US 2000000 /* max_clock_pullback */
#define CFG_DRIFT_PPM 5            /* clock_drift_ppm */
#define CFG_SYNC_TIMEOUT_US 2500000 /* sync_timeout */
#define CFG_MAX_LOSS_PERMILLE 250  /* max_loss x 1000 */
#define CFG_LOSS_WINDOW_US 1000000 /* loss_window */
#define CFG_CATCHUP_PERMILLE 250   /* catchup x 1000 */

#define CFG_PERIOD_US (1000000UL / GLORY_STEP_RATE)
#define CFG_CATCHUP_US (CFG_PERIOD_US - (CFG_PERIOD_US * CFG_CATCHUP_PERMILLE + 500) / 1000)

/* The UART: the radio receiver's data out at the air rate, 8N1. */
#define UART_BAUD 6200UL
#define UART_UBRR ((F_CPU + 8UL * UART_BAUD) / (16UL * UART_BAUD) - 1) /* 160: 6211 bit/s */

/* The step output runs this long after the receiver's schedule (grx2_tick's t_us), so that
 * every edge is set by the timer's compare unit on time whatever the main loop is doing (a
 * frame's MAC, a tick): the receiver's times plus a constant, not plus the loop's latency. */
#define STEP_DELAY_US 5000UL
/* A step is one period of a square wave: STEP high for half of the shortest step interval
 * (the catch-up period), then low until the next step. */
#define STEP_HIGH_US (CFG_CATCHUP_US / 2)
/* The direction pins are set this long before the rising STEP edge (A4988: 200 ns,
 * DRV8825: 650 ns, TMC2208: 20 ns). */
#define DIR_SETUP_US 2

/* The reservation runs ahead (nvring.h): kept at least one reserve + NV_MARGIN above the
 * receiver's counter and the robot's clock, written 2 reserves + NV_MARGIN ahead; NV_LEAD bounds
 * how far a stored value leads a time the base station reached (+ max_frame_age, 50 ticks). */
#define NV_MARGIN 32u
#define NV_LEAD (2u * CFG_COUNTER_RESERVE + NV_MARGIN + CFG_MAX_FRAME_AGE_US / 10000u)

#define TICK_US 1000U /* grx2_tick and the LED, every millisecond */

/* EEPROM map (1024 bytes): the counter reservation ring (64 cells of 10 bytes: the 40-bit
 * value big-endian, then its complement: nvstore.EepromCounterStore's cells), the link key in
 * the last 16 bytes (provisioned with avrdude; docs/real_robot.md). */
#define NV_SLOTS 64
#define NV_CELL_BYTES 10
#define EE_KEY_ADDR 1008

#endif
