/* Glory robot firmware: the ATmega328P's pins (docs/real_robot.md, "The robot's board").
 *
 *   PB0..PB3 (D8..D11)  STEP of the drivers of spokes 1..4 (one port: the four edges at once)
 *   PC0..PC3 (A0..A3)   DIR of spokes 1..4 (high: +1, toward the shell)
 *   PD7 (D7)            EN of all four drivers, active low
 *   PB5 (D13)           status LED (the Uno's "L")
 *   PD0 (RXD)           radio receiver's data out (6200 bit/s, 8N1)
 *   PC4/PC5 (SDA/SCL)   DS3231 real-time clock, I2C at 400 kHz
 *   PD4 (T0)            DS3231 32.768 kHz output (the robot's clock: Timer0 counts it)
 *   PD3, PD5, PB4       profiling outputs (receiver ready, frame being decoded, MAC being
 *                       computed): the simulator times them; unconnected on the robot
 */
#ifndef GLORY_BOARD_H
#define GLORY_BOARD_H

#include <avr/io.h>

#define STEP_PORT PORTB
#define STEP_DDR DDRB
#define STEP_MASK 0x0F
#define DIR_PORT PORTC
#define DIR_DDR DDRC
#define DIR_MASK 0x0F
#define EN_BIT PD7
#define LED_BIT PB5
#define PROF_READY PD3 /* PORTD */
#define PROF_FRAME PD5 /* PORTD */
#define PROF_MAC PB4   /* PORTB */

#endif
