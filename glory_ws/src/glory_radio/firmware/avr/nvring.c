/* The EEPROM counter ring: see nvring.h. */
#include "nvring.h"

#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <util/atomic.h>

#include "config.h"
#include "glory_rx2.h"

static uint64_t durable;      /* the newest valid value in the ring */
static int8_t newest = -1;    /* its slot, -1: blank ring */
static uint8_t cell[NV_CELL_BYTES];
static uint16_t w_addr;
static volatile uint8_t w_pos = NV_CELL_BYTES; /* bytes of `cell` written; NV_CELL_BYTES: idle */
static uint64_t w_value;
static volatile uint8_t w_check; /* a cell completed: verify it */
volatile uint16_t nv_bytes_written, nv_verify_fail, nv_cold_writes, nv_cells_written;

static uint64_t cell_value(uint16_t addr, uint8_t *valid)
{
    uint64_t v = 0, c = 0;
    for (uint8_t i = 0; i < 5; i++) {
        v = v << 8 | eeprom_read_byte((const uint8_t *)(addr + i));
        c = c << 8 | eeprom_read_byte((const uint8_t *)(addr + 5 + i));
    }
    *valid = (v ^ c) == GRX2_COUNTER_MAX;
    return v;
}

uint64_t nv_load(void)
{
    durable = 0;
    newest = -1;
    for (uint8_t i = 0; i < NV_SLOTS; i++) {
        uint8_t ok;
        uint64_t v = cell_value((uint16_t)i * NV_CELL_BYTES, &ok);
        if (ok && (newest < 0 || v > durable)) {
            durable = v;
            newest = (int8_t)i;
        }
    }
    return durable;
}

uint64_t nv_durable(void)
{
    nv_poll();
    return durable;
}

uint8_t nv_busy(void) { return w_pos < NV_CELL_BYTES; }

static void write_byte(void)
{
    nv_bytes_written++;
    eeprom_write_byte((uint8_t *)(w_addr + w_pos), cell[w_pos]);
    EECR |= _BV(EERIE); /* EE_READY when this byte is done */
}

/* A byte is done: the next one, or the cell is complete (verified by nv_poll, outside the
 * interrupt: an interrupt this short delays no step edge). */
ISR(EE_READY_vect)
{
    EECR &= (uint8_t)~_BV(EERIE);
    if (++w_pos < NV_CELL_BYTES)
        write_byte();
    else
        w_check = 1;
}

void nv_poll(void)
{
    if (!w_check)
        return;
    w_check = 0;
    uint8_t ok;
    uint64_t v = cell_value(w_addr, &ok);
    if (ok && v == w_value) {
        durable = v;
        newest = (int8_t)(w_addr / NV_CELL_BYTES);
        nv_cells_written++;
    } else {
        nv_verify_fail++;
    }
}

int nv_start(uint64_t value)
{
    nv_poll();
    if (nv_busy() || value > GRX2_COUNTER_MAX)
        return -1;
    uint64_t c = value ^ GRX2_COUNTER_MAX;
    for (uint8_t i = 0; i < 5; i++) {
        cell[4 - i] = (uint8_t)(value >> (8 * i));
        cell[9 - i] = (uint8_t)(c >> (8 * i));
    }
    w_value = value;
    w_addr = (uint16_t)((newest + 1) % NV_SLOTS) * NV_CELL_BYTES;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        w_pos = 0;
        write_byte();
    }
    return 0;
}

static void wait_idle(void)
{
    for (;;) {
        cli();
        if (!nv_busy())
            break;
        sleep_enable();
        sei();
        sleep_cpu();
        sleep_disable();
    }
    sei();
}

int nv_require(uint64_t value, uint64_t ahead)
{
    if (value > GRX2_COUNTER_MAX)
        return 1;
    /* Covered by the durable cell: a write in progress goes to another cell, this one stays. */
    if (nv_durable() >= value)
        return 0;
    wait_idle();
    if (nv_durable() >= value)
        return 0;
    nv_cold_writes++;
    if (ahead < value)
        ahead = value;
    if (ahead > GRX2_COUNTER_MAX)
        ahead = GRX2_COUNTER_MAX;
    if (nv_start(ahead))
        return 1;
    wait_idle();
    return nv_durable() >= value ? 0 : 1;
}
