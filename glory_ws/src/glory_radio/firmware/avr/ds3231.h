/* DS3231 real-time clock on the TWI (I2C) bus: time in whole seconds since 1970 (UTC), the
 * oscillator-stop flag. Polled master at 400 kHz, every wait bounded (a missing or stuck
 * device is an error, never a hang). */
#ifndef GLORY_DS3231_H
#define GLORY_DS3231_H

#include <stdint.h>

#define DS3231_ADDR 0x68

void ds3231_init(void);
/* The time [s since 1970] in *secs and the oscillator-stop flag in *osf (1: the clock lost
 * time, its battery failed). 0, or -1 when the bus failed. */
int ds3231_read(uint32_t *secs, uint8_t *osf);
/* Set the time (the DS3231 restarts its second at this write) and clear the flag. 0 or -1. */
int ds3231_write(uint32_t secs);

#endif
