/* Thin hardware layer: everything the logic touches on the chip goes through here, so the
 * logic builds and is tested on the host (firmware/test/fake_hal.cpp) as well as on the AVR
 * (hal_avr.c, uart_avr.c). Functions are small and never wait. */
#ifndef SNP_HAL_H
#define SNP_HAL_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Starts the board clock (Timer0) and enables interrupts; before app_init. */
void hal_clock_init(void);
/* Free-running board clock in microseconds (Arduino micros(): 4 us steps, wraps at 2^32). */
uint32_t hal_micros(void);

/* HX711: DOUT is an input with pull-up (unplugged reads 1 = never ready); SCK idles low. */
void hal_hx711_init(void);
uint8_t hal_hx711_dout(void);
void hal_hx711_sck(uint8_t high);
/* One SCK pulse, returns DOUT sampled while SCK is high. Interrupts are off only for the
 * high phase (about 1 us), so no ISR can stretch it towards the 60 us power-down limit. */
uint8_t hal_hx711_pulse(void);

/* Servo on OC1A: Timer1 fast PWM, 50 Hz, one tick = 0.5 us. ticks = 0 stops the output. */
void hal_servo_init(void);
void hal_servo_set_ticks(uint16_t ticks);

/* Vibrator: Timer0 PWM on an OC0x pin (Arduino pin number); duty 0..255, 0 = low. hal_vib_set
 * does nothing for a pin hal_vib_pin_ok refuses (-1, none, included). */
uint8_t hal_vib_pin_ok(int8_t pin);
void hal_vib_set(int8_t pin, uint8_t duty);

void hal_led(uint8_t on);

/* EEPROM, byte at a time: a write starts only when hal_eeprom_ready() (3.4 ms each). */
uint8_t hal_eeprom_read(uint16_t addr);
uint8_t hal_eeprom_ready(void);
void hal_eeprom_write(uint16_t addr, uint8_t value);

/* Watchdog and reset cause (MCUSR as saved in .init3, SNP_RESET_FLAGS_* layout). */
void hal_wdt_start(void);
void hal_wdt_kick(void);
uint8_t hal_reset_flags(void);

/* UART0, interrupt driven ring buffers. */
void hal_uart_init(uint32_t baud);
int16_t hal_uart_getc(void);      /* -1 when empty */
uint8_t hal_uart_tx_free(void);   /* bytes that fit without waiting */
/* A frame is written into the ring past the bytes queued so far (hal_uart_tx_put at offset k,
 * any order: COBS code bytes are filled in last) and handed to the transmitter at once by
 * hal_uart_tx_commit(n). The caller checks hal_uart_tx_free() >= n first. */
void hal_uart_tx_put(uint8_t k, uint8_t byte);
void hal_uart_tx_commit(uint8_t n);
uint8_t hal_uart_rx_capacity(void);

#ifdef __cplusplus
}
#endif

#endif /* SNP_HAL_H */
