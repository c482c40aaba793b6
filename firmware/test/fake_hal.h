// Host stand-in for the chip behind hal.h: a clock the test advances, an HX711 model that
// behaves like the datasheet (DOUT low when ready, MSB first, 25th-27th pulse sets the next
// gain, DOUT high again after the 25th pulse, SCK high > 60 us powers down), the servo and
// vibrator outputs as recorded values, a 1 KB EEPROM, and the UART as two byte queues.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

struct FakeHx711 {
    bool plugged = true;
    bool stuck_low = false;   // DOUT never goes high again: a desynced/broken chip
    uint32_t period_us = 12500;
    int32_t value = 0;        // next conversion result (24-bit two's complement)
    uint32_t next_ready_us = 0;
    bool ready = false;
    uint8_t pulses = 0;       // pulses into the current read
    uint8_t gain_pulses = 1;  // selected by the last read's extra pulses
    uint32_t conversions = 0;
    bool sck = false;
    uint32_t sck_high_since = 0;
    bool powered_down = false;
};

struct FakeBoard {
    uint32_t now_us = 0;
    FakeHx711 hx;
    std::vector<std::pair<uint32_t, uint16_t>> servo_writes;  // (time, ticks)
    uint16_t servo_ticks = 0;
    bool servo_init = false;
    int8_t vib_pin = -1;
    uint8_t vib_duty = 0;
    uint8_t eeprom[1024];
    uint32_t eeprom_writes = 0;
    uint32_t eeprom_busy_until = 0;
    std::deque<uint8_t> rx;   // host -> board
    std::vector<uint8_t> tx;  // board -> host
    uint8_t tx_room = 96;
    uint8_t tx_stage[256] = {};  // a frame being written (hal_uart_tx_put), not yet committed
    uint8_t reset_flags = 1;  // power-on
    uint32_t baud = 0;
    bool wdt = false;
    uint32_t wdt_kicks = 0;
    bool led = false;
};

extern FakeBoard board;
void fake_reset();                 // fresh board, erased EEPROM
void fake_advance(uint32_t us);    // move time on (HX711 conversions follow)
