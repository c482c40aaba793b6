/* Pin map and board identity, chosen at compile time from the MCU (see /work/notes/pinmap.md). */
#ifndef SNP_BOARD_H
#define SNP_BOARD_H

#include "snp_messages.h" /* SNP_BOARD_TYPE_* */

#if defined(__AVR_ATmega2560__)
/* Mega: D2 = PE4, D3 = PE5, OC1A = D11 = PB5, OC0B = D4 = PG5, LED D13 = PB7. */
#define BOARD_HX_DOUT_PIN PINE
#define BOARD_HX_DOUT_PORT PORTE
#define BOARD_HX_DOUT_DDR DDRE
#define BOARD_HX_DOUT_BIT 4
#define BOARD_HX_SCK_PORT PORTE
#define BOARD_HX_SCK_DDR DDRE
#define BOARD_HX_SCK_BIT 5
#define BOARD_SERVO_DDR DDRB
#define BOARD_SERVO_PORT PORTB
#define BOARD_SERVO_BIT 5
#define BOARD_LED_PORT PORTB
#define BOARD_LED_DDR DDRB
#define BOARD_LED_BIT 7
#define BOARD_VIB_OC0B_ARDUINO_PIN 4
#define BOARD_VIB_OC0A_ARDUINO_PIN (-1) /* OC0A is the LED pin on the Mega: not offered */
#define BOARD_VIB_DDR DDRG
#define BOARD_VIB_PORT PORTG
#define BOARD_VIB_OC0B_BIT 5
#define BOARD_VIB_OC0A_BIT 5 /* unused: no OC0A pin offered */
#define BOARD_TYPE SNP_BOARD_TYPE_MEGA_ATMEGA2560
#else
/* Uno/Nano (ATmega328P): D2 = PD2, D3 = PD3, OC1A = D9 = PB1, OC0B = D5 = PD5, OC0A = D6 = PD6. */
#define BOARD_HX_DOUT_PIN PIND
#define BOARD_HX_DOUT_PORT PORTD
#define BOARD_HX_DOUT_DDR DDRD
#define BOARD_HX_DOUT_BIT 2
#define BOARD_HX_SCK_PORT PORTD
#define BOARD_HX_SCK_DDR DDRD
#define BOARD_HX_SCK_BIT 3
#define BOARD_SERVO_DDR DDRB
#define BOARD_SERVO_PORT PORTB
#define BOARD_SERVO_BIT 1
#define BOARD_LED_PORT PORTB
#define BOARD_LED_DDR DDRB
#define BOARD_LED_BIT 5
#define BOARD_VIB_OC0B_ARDUINO_PIN 5
#define BOARD_VIB_OC0A_ARDUINO_PIN 6
#define BOARD_VIB_DDR DDRD
#define BOARD_VIB_PORT PORTD
#define BOARD_VIB_OC0B_BIT 5
#define BOARD_VIB_OC0A_BIT 6
#if defined(ARDUINO_AVR_NANO)
#define BOARD_TYPE SNP_BOARD_TYPE_NANO_ATMEGA328P
#else
#define BOARD_TYPE SNP_BOARD_TYPE_UNO_ATMEGA328P
#endif
#endif

#define BOARD_F_CPU_HZ 16000000UL

#endif /* SNP_BOARD_H */
