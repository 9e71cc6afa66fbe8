/* The counter reservation in EEPROM: nvstore.EepromCounterStore's ring on the ATmega328P.
 *
 * 64 cells of 10 bytes (the 40-bit value big-endian, then its complement), written round
 * robin after the newest valid cell; a blank cell (all 0xFF) or one torn by a power cut fails
 * the complement and is ignored. A byte takes 3.3 ms to write (datasheet: 26 368 cycles of the
 * 8 MHz calibration oscillator; simavr: 3.4 ms), a cell 34 ms: far too long to wait for while
 * a frame is pending, so writes are interrupt driven (EE_READY) and run ahead of need
 * (nv_background: the durable value stays at least one reserve above the receiver's counter
 * and the robot's clock), and the receiver's nv_write (nv_require) is then already durable.
 * Only a counter beyond that margin (a base station clock step) waits for a write. */
#ifndef GLORY_NVRING_H
#define GLORY_NVRING_H

#include <stdint.h>

/* Read the ring: the newest valid value (0: blank). */
uint64_t nv_load(void);
/* The value durable in EEPROM now (written and verified). */
uint64_t nv_durable(void);
/* Start writing `value` (> durable) in the background; 0, or -1 while a write runs. */
int nv_start(uint64_t value);
/* Verify a cell whose write completed (the main loop calls it; nv_durable does too). */
void nv_poll(void);
/* A write in progress. */
uint8_t nv_busy(void);
/* `value` durable: already, or by a write now (sleeping until it completes: the UART and the
 * step output run on their interrupts meanwhile). 0, or 1 when it could not be stored. */
int nv_require(uint64_t value, uint64_t ahead);

extern volatile uint16_t nv_bytes_written, nv_verify_fail, nv_cold_writes, nv_cells_written;

#endif
