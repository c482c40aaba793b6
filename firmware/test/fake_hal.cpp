// fake_hal.h implementation of hal.h.
#include "fake_hal.h"

#include <cstring>

#include "hal.h"

FakeBoard board;

void fake_reset()
{
    board = FakeBoard();
    std::memset(board.eeprom, 0xFF, sizeof board.eeprom);
    board.hx.next_ready_us = board.hx.period_us;
}

static void hx_update()
{
    FakeHx711 &h = board.hx;
    if (h.sck && board.now_us - h.sck_high_since > 60u) {
        if (!h.powered_down) {
            h.powered_down = true;
            h.ready = false;
        }
    }
    if (h.powered_down || !h.plugged) {
        return;
    }
    while (board.now_us >= h.next_ready_us) {
        if (!(h.pulses >= 1 && h.pulses <= 24)) { /* not in the middle of a read */
            h.ready = true; /* a new conversion replaces an unread one */
            h.pulses = 0;
            h.conversions++;
        }
        h.next_ready_us += h.period_us;
    }
}

void fake_advance(uint32_t us)
{
    board.now_us += us;
    hx_update();
}

extern "C" {

uint32_t hal_micros(void)
{
    hx_update();
    return board.now_us;
}

void hal_hx711_init(void) {}

uint8_t hal_hx711_dout(void)
{
    hx_update();
    const FakeHx711 &h = board.hx;
    if (!h.plugged) {
        return 1; /* pull-up */
    }
    if (h.stuck_low) {
        return 0;
    }
    return h.ready && h.pulses < 25 ? (h.pulses == 0 ? 0 : (uint8_t)((((uint32_t)h.value) >> (24 - h.pulses)) & 1u)) : 1;
}

void hal_hx711_sck(uint8_t high)
{
    FakeHx711 &h = board.hx;
    if (high && !h.sck) {
        h.sck_high_since = board.now_us;
    }
    if (!high && h.sck && h.powered_down) {
        /* wake-up: reset, gain back to 128, first conversion after settling */
        h.powered_down = false;
        h.gain_pulses = 1;
        h.pulses = 0;
        h.ready = false;
        h.next_ready_us = board.now_us + 4u * h.period_us;
    }
    h.sck = high;
}

uint8_t hal_hx711_pulse(void)
{
    FakeHx711 &h = board.hx;
    if (!h.plugged) {
        return 1;
    }
    if (h.stuck_low) {
        return 0;
    }
    uint8_t bit = 1;
    if (h.ready || (h.pulses >= 25 && h.pulses < 27)) {
        h.pulses++;
        if (h.pulses <= 24) {
            bit = (uint8_t)((((uint32_t)h.value) >> (24 - h.pulses)) & 1u);
        } else {
            h.ready = false; /* DOUT high from the 25th pulse on */
            h.gain_pulses = (uint8_t)(h.pulses - 24);
        }
    }
    return bit;
}

void hal_servo_init(void) { board.servo_init = true; }

void hal_servo_set_ticks(uint16_t ticks)
{
    board.servo_ticks = ticks;
    board.servo_writes.push_back({board.now_us, ticks});
}

uint8_t hal_vib_pin_ok(int8_t pin) { return pin == 5 || pin == 6; }

void hal_vib_set(int8_t pin, uint8_t duty)
{
    if (!hal_vib_pin_ok(pin)) {
        return; /* as hal_avr.c: no PWM pin (or -1), nothing driven */
    }
    board.vib_pin = pin;
    board.vib_duty = duty;
}

void hal_led(uint8_t on) { board.led = on; }

uint8_t hal_eeprom_read(uint16_t addr) { return addr < sizeof board.eeprom ? board.eeprom[addr] : 0xFF; }
uint8_t hal_eeprom_ready(void) { return board.now_us >= board.eeprom_busy_until; }

void hal_eeprom_write(uint16_t addr, uint8_t value)
{
    if (addr < sizeof board.eeprom) {
        board.eeprom[addr] = value;
    }
    board.eeprom_writes++;
    board.eeprom_busy_until = board.now_us + 3400u;
}

void hal_wdt_start(void) { board.wdt = true; }
void hal_wdt_kick(void) { board.wdt_kicks++; }
uint8_t hal_reset_flags(void) { return board.reset_flags; }

void hal_uart_init(uint32_t baud) { board.baud = baud; }

int16_t hal_uart_getc(void)
{
    if (board.rx.empty()) {
        return -1;
    }
    uint8_t c = board.rx.front();
    board.rx.pop_front();
    return c;
}

uint8_t hal_uart_tx_free(void) { return board.tx_room; }

void hal_uart_tx_put(uint8_t k, uint8_t byte) { board.tx_stage[k] = byte; }

void hal_uart_tx_commit(uint8_t n)
{
    if (n > board.tx_room) {
        __builtin_trap();  // the firmware must check hal_uart_tx_free() first
    }
    board.tx.insert(board.tx.end(), board.tx_stage, board.tx_stage + n);
}

uint8_t hal_uart_rx_capacity(void) { return 64; }

}  // extern "C"
