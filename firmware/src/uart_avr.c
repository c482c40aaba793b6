/* UART0 with interrupt-driven rings. The ISRs only move bytes; framing is the main loop's.
 * Own driver rather than HardwareSerial: exact ring sizes, overflow detection, no Print/Stream
 * vtables, and a write that never waits (callers check hal_uart_tx_free first). */
#ifdef __AVR__
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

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

struct uart {
    volatile uint8_t rx_head, rx_count, rx_lost;
    volatile uint8_t tx_head, tx_count;
    uint8_t tx_tail;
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
    if (uart.rx_count < UART_RX_SIZE) {
        uart.rx[(uint8_t)(uart.rx_head + uart.rx_count) & (UART_RX_SIZE - 1u)] = b;
        uart.rx_count++;
    } else {
        uart.rx_lost = 1;
    }
}

ISR(UART_UDRE_VECT)
{
    if (uart.tx_count) {
        UDR0 = uart.tx[uart.tx_head];
        uart.tx_head = (uint8_t)((uart.tx_head + 1u) & (UART_TX_SIZE - 1u));
        uart.tx_count--;
    }
    if (!uart.tx_count) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
    }
}

int16_t hal_uart_getc(void)
{
    int16_t c = -1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (uart.rx_count) {
            c = uart.rx[uart.rx_head];
            uart.rx_head = (uint8_t)((uart.rx_head + 1u) & (UART_RX_SIZE - 1u));
            uart.rx_count--;
        }
    }
    return c;
}

/* noinline (measured): inlined by LTO it cost 2 B more */
__attribute__((noinline)) uint8_t hal_uart_tx_free(void) { return (uint8_t)(UART_TX_SIZE - uart.tx_count); }

/* tx_tail (= tx_head + tx_count) is the main loop's alone: the ISR moves tx_head and tx_count
 * together, so their sum cannot be read safely outside an atomic block, tx_tail can. */
/* noinline (measured): inlined by LTO it cost 38 B more */
__attribute__((noinline)) void hal_uart_tx_put(uint8_t k, uint8_t byte) { uart.tx[(uint8_t)(uart.tx_tail + k) & (UART_TX_SIZE - 1u)] = byte; }

void hal_uart_tx_commit(uint8_t n)
{
    uart.tx_tail = (uint8_t)((uart.tx_tail + n) & (UART_TX_SIZE - 1u));
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        uart.tx_count = (uint8_t)(uart.tx_count + n);
    }
    UCSR0B |= _BV(UDRIE0);
}

uint8_t hal_uart_rx_overflow(void)
{
    uint8_t lost = uart.rx_lost;
    uart.rx_lost = 0;
    return lost;
}

uint8_t hal_uart_rx_capacity(void) { return UART_RX_SIZE; }
#endif /* __AVR__ */
