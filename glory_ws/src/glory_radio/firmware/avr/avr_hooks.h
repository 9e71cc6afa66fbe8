/* Included before glory_rx2.c in the AVR build (-include): the MAC's profiling pin. */
#include <avr/io.h>
#define GRX2_MAC_ENTER() (PORTB |= _BV(PB4))
#define GRX2_MAC_EXIT() (PORTB &= (uint8_t)~_BV(PB4))
