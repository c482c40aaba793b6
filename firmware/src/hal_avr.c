/* AVR implementation of hal.h: direct register access, pins from board.h. Timer0 and micros()
 * are the Arduino core's (wiring.c), Timer1 is ours alone. */
#ifdef __AVR__
#include <avr/eeprom.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include <Arduino.h>

#include "board.h"
#include "hal.h"

#ifdef SNP_NO_ARDUINO_CORE
/* The Make build links no Arduino core: of its init() only Timer0 is needed (fast PWM, clk/64,
 * for the vibrator's OC0x and this clock), and of its Timer0 ISR only the overflow count,
 * which is all micros() reads. Same clock as the core's: 4 us steps, wraps at 2^32 us. */
static volatile uint32_t clock_overflows;

ISR(TIMER0_OVF_vect) { clock_overflows++; }

void hal_clock_init(void)
{
    TCCR0A = _BV(WGM01) | _BV(WGM00);
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(TOIE0);
    sei();
}

uint32_t hal_micros(void)
{
    uint8_t sreg = SREG;
    cli();
    uint32_t m = clock_overflows;
    uint8_t t = TCNT0;
    if ((TIFR0 & _BV(TOV0)) && t < 255u) {
        m++; /* overflowed since the ISR last ran: not yet counted */
    }
    SREG = sreg;
    return ((m << 8) + t) * 4u; /* 64 cycles per tick at 16 MHz */
}
#else
void hal_clock_init(void) {} /* the Arduino core's init() set Timer0 up before setup() */
uint32_t hal_micros(void) { return micros(); }
#endif

void hal_hx711_init(void)
{
    BOARD_HX_DOUT_DDR &= (uint8_t)~_BV(BOARD_HX_DOUT_BIT);
    BOARD_HX_DOUT_PORT |= _BV(BOARD_HX_DOUT_BIT); /* pull-up: a missing chip never looks ready */
    BOARD_HX_SCK_PORT &= (uint8_t)~_BV(BOARD_HX_SCK_BIT);
    BOARD_HX_SCK_DDR |= _BV(BOARD_HX_SCK_BIT);
}

uint8_t hal_hx711_dout(void) { return (BOARD_HX_DOUT_PIN & _BV(BOARD_HX_DOUT_BIT)) ? 1u : 0u; }

void hal_hx711_sck(uint8_t high)
{
    if (high) {
        BOARD_HX_SCK_PORT |= _BV(BOARD_HX_SCK_BIT);
    } else {
        BOARD_HX_SCK_PORT &= (uint8_t)~_BV(BOARD_HX_SCK_BIT);
    }
}

uint8_t hal_hx711_pulse(void)
{
    uint8_t sreg = SREG;
    cli();
    BOARD_HX_SCK_PORT |= _BV(BOARD_HX_SCK_BIT); /* sbi: 2 cycles */
    /* HX711: SCK high >= 0.2 us, DOUT valid <= 0.1 us after the rising edge. 6 cycles
     * (0.375 us) plus the sampling instruction keep both with margin. */
    __builtin_avr_delay_cycles(6);
    uint8_t bit = (BOARD_HX_DOUT_PIN & _BV(BOARD_HX_DOUT_BIT)) ? 1u : 0u;
    BOARD_HX_SCK_PORT &= (uint8_t)~_BV(BOARD_HX_SCK_BIT);
    SREG = sreg;
    __builtin_avr_delay_cycles(4); /* SCK low >= 0.2 us before the next pulse */
    return bit;
}

void hal_servo_init(void)
{
    /* Fast PWM mode 14 (TOP = ICR1), clk/8: 0.5 us per tick, 40000 ticks = 20 ms frame.
     * OCR1A is double-buffered at BOTTOM, so a new pulse never cuts a frame short. */
    TCCR1B = 0;
    TCCR1A = _BV(WGM11);
    ICR1 = 39999u;
    TCNT1 = 0;
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11);
    BOARD_SERVO_PORT &= (uint8_t)~_BV(BOARD_SERVO_BIT);
    BOARD_SERVO_DDR |= _BV(BOARD_SERVO_BIT);
}

/* noinline (measured, session 4): -2 B */
__attribute__((noinline)) void hal_servo_set_ticks(uint16_t ticks)
{
    if (ticks == 0u) {
        TCCR1A &= (uint8_t)~_BV(COM1A1); /* pin back to PORT: low */
        return;
    }
    /* Fast PWM sets OC1A at BOTTOM and clears it after TCNT1 == OCR1A, so the pin is high for
     * OCR1A + 1 ticks: write ticks - 1 for a pulse of exactly `ticks`. One write per change. */
    OCR1A = (uint16_t)(ticks - 1u);
    TCCR1A |= _BV(COM1A1);
}

uint8_t hal_vib_pin_ok(int8_t pin)
{
    return pin == BOARD_VIB_OC0B_ARDUINO_PIN || (BOARD_VIB_OC0A_ARDUINO_PIN >= 0 && pin == BOARD_VIB_OC0A_ARDUINO_PIN);
}

void hal_vib_set(int8_t pin, uint8_t duty)
{
    if (!hal_vib_pin_ok(pin)) {
        return;
    }
    uint8_t oc0b = pin == BOARD_VIB_OC0B_ARDUINO_PIN;
    uint8_t com = oc0b ? _BV(COM0B1) : _BV(COM0A1);
    /* an output, PORT low: the timer drives it while COM is set (the two OC0x pins share a port
     * on the 328P; the Mega offers OC0B only). Not pinMode/digitalWrite: they also switch the
     * timer's PWM off and cost ~300 B of flash. */
    uint8_t bit = oc0b ? _BV(BOARD_VIB_OC0B_BIT) : _BV(BOARD_VIB_OC0A_BIT);
    uint8_t sreg = SREG;
    cli();
    if (duty == 0xFFu) {
        BOARD_VIB_PORT |= bit;
    } else {
        BOARD_VIB_PORT &= (uint8_t)~bit;
    }
    BOARD_VIB_DDR |= bit;
    SREG = sreg;
    /* 0 and full duty are the PORT level, as analogWrite does: a compare at TOP is "constantly
     * high" on the silicon, but simavr's timer leaves the pin low there (measured) */
    if (duty == 0u || duty == 0xFFu) {
        TCCR0A &= (uint8_t)~com;
        return;
    }
    if (oc0b) {
        OCR0B = duty;
    } else {
        OCR0A = duty;
    }
    TCCR0A |= com; /* Timer0 already runs fast PWM for millis() */
}

void hal_led(uint8_t on)
{
    BOARD_LED_DDR |= _BV(BOARD_LED_BIT);
    if (on) {
        BOARD_LED_PORT |= _BV(BOARD_LED_BIT);
    } else {
        BOARD_LED_PORT &= (uint8_t)~_BV(BOARD_LED_BIT);
    }
}

/* noinline (measured): inlined by LTO it cost 6 B more */
/* The EEPROM registers directly (what avr-libc's eeprom_read_byte/eeprom_write_byte do, without
 * their call layer): a read waits for a write in progress; a write is started only when ready
 * (the writer checks hal_eeprom_ready), erase+write mode (EEPM = 0, the reset value). */
/* noinline (measured): inlined by LTO it cost 6 B more */
__attribute__((noinline)) uint8_t hal_eeprom_read(uint16_t addr)
{
    while (EECR & _BV(EEPE)) {
    }
    EEAR = addr;
    __asm__ volatile("sbi %0, %1" ::"I"(_SFR_IO_ADDR(EECR)), "I"(EERE)); /* (|= came out as ld/ori/st) */
    return EEDR;
}
uint8_t hal_eeprom_ready(void) { return eeprom_is_ready(); }
void hal_eeprom_write(uint16_t addr, uint8_t value)
{
    EEAR = addr;
    EEDR = value;
    uint8_t sreg = SREG;
    cli();
    /* EEPE must be set within 4 cycles of EEMPE: two sbi back to back, interrupts off */
    __asm__ volatile("sbi %0, %1\n\tsbi %0, %2" ::"I"(_SFR_IO_ADDR(EECR)), "I"(EEMPE), "I"(EEPE));
    SREG = sreg;
}

void hal_wdt_start(void) { wdt_enable(WDTO_250MS); }
void hal_wdt_kick(void) { wdt_reset(); }
#endif /* __AVR__ */
