/* UART0 with interrupt-driven rings. The ISRs only move bytes; framing is the main loop's.
 * Own driver rather than HardwareSerial: exact ring sizes, overflow detection, no Print/Stream
 * vtables, and a write that never waits (callers check hal_uart_tx_free first). */
#ifdef __AVR__
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal.h"

#define UART_RX_SIZE 64u /* one full frame (the host window is 64 bytes); a power of 2 */
#define UART_TX_SIZE 64u /* one full frame (62 bytes max); events wait for room */

#if defined(USART0_RX_vect)
#define UART_RX_VECT USART0_RX_vect
#define UART_UDRE_VECT USART0_UDRE_vect
#else
#define UART_RX_VECT USART_RX_vect
#define UART_UDRE_VECT USART_UDRE_vect
#endif

/* Each ring has two free-running 8-bit counters, each written by one side only (RX: the ISR
 * moves rx_in, the main loop rx_out; TX: the main loop moves tx_in at commit, the ISR tx_out):
 * the fill is in - out (mod 256, at most the ring size, a power of 2 dividing 256), a byte is
 * read atomically, so neither side needs an interrupts-off section. */
struct uart {
    volatile uint8_t rx_in, rx_out;
    volatile uint8_t tx_in, tx_out;
    uint8_t rx[UART_RX_SIZE];
    uint8_t tx[UART_TX_SIZE];
};
static struct uart uart;

void hal_uart_init(uint32_t baud)
{
    /* U2X: 115200 baud is -3.5 % off at 16 MHz without it, +2.1 % with it */
    uint16_t ubrr = (uint16_t)((F_CPU / 4u / baud - 1u) / 2u);
    UCSR0A = _BV(U2X0);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

ISR(UART_RX_VECT)
{
    uint8_t b = UDR0;
    uint8_t in = uart.rx_in;
    if ((uint8_t)(in - uart.rx_out) < UART_RX_SIZE) { /* else dropped: the frame's CRC fails, the host retransmits */
        uart.rx[in & (UART_RX_SIZE - 1u)] = b;
        uart.rx_in = (uint8_t)(in + 1u);
    }
}

ISR(UART_UDRE_VECT)
{
    uint8_t out = uart.tx_out;
    if (out != uart.tx_in) {
        UDR0 = uart.tx[out & (UART_TX_SIZE - 1u)];
        uart.tx_out = ++out;
    }
    if (out == uart.tx_in) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
    }
}

/* noinline (measured with the counters below: -46 B against inline) */
__attribute__((noinline)) int16_t hal_uart_getc(void)
{
    uint8_t out = uart.rx_out;
    if (out == uart.rx_in) {
        return -1;
    }
    uint8_t c = uart.rx[out & (UART_RX_SIZE - 1u)];
    uart.rx_out = (uint8_t)(out + 1u);
    return c;
}

/* noinline (measured): inlined by LTO it cost 2 B more */
__attribute__((noinline)) uint8_t hal_uart_tx_free(void) { return (uint8_t)(UART_TX_SIZE - (uint8_t)(uart.tx_in - uart.tx_out)); }

/* The frame is written past tx_in, which the ISR does not pass: it sends up to tx_in only. */
/* noinline (measured): inlined by LTO it cost 38 B more */
__attribute__((noinline)) void hal_uart_tx_put(uint8_t k, uint8_t byte) { uart.tx[(uint8_t)(uart.tx_in + k) & (UART_TX_SIZE - 1u)] = byte; }

/* noinline (measured: -12 B; without the atomic block LTO inlined it into two callers) */
__attribute__((noinline)) void hal_uart_tx_commit(uint8_t n)
{
    uart.tx_in = (uint8_t)(uart.tx_in + n);
    UCSR0B |= _BV(UDRIE0); /* the ISR turns it off again when tx_out reaches tx_in */
}

uint8_t hal_uart_rx_capacity(void) { return UART_RX_SIZE; }
#endif /* __AVR__ */
