/* Servo driver: limits and bookkeeping; the waveform is entirely Timer1's (hal_servo_*). */
#include "servo.h"

#include "hal.h"

void servo_attach(struct servo *s, uint16_t min_us, uint16_t max_us)
{
    s->min_ticks = (uint16_t)(min_us * SERVO_TICKS_PER_US);
    s->max_ticks = (uint16_t)(max_us * SERVO_TICKS_PER_US);
    if (!s->attached) { /* ticks is 0 while detached (zeroed, servo_detach; writes need attached) */
        s->attached = 1;
        hal_servo_init();
    }
}

void servo_detach(struct servo *s)
{
    s->attached = 0;
    s->ticks = 0;
    hal_servo_set_ticks(0);
}

uint8_t servo_write_ticks(struct servo *s, uint16_t ticks)
{
    if (!s->attached) {
        return 0;
    }
    uint8_t clamped = 0;
    if (ticks < s->min_ticks) {
        ticks = s->min_ticks;
        clamped = 1;
    } else if (ticks > s->max_ticks) {
        ticks = s->max_ticks;
        clamped = 1;
    }
    if (ticks != s->ticks) {
        s->ticks = ticks;
        hal_servo_set_ticks(ticks);
    }
    return clamped;
}

uint8_t servo_write_us(struct servo *s, uint16_t pulse_us)
{
    return servo_write_ticks(s, (uint16_t)(pulse_us * SERVO_TICKS_PER_US));
}

uint16_t servo_read_ticks(const struct servo *s) { return s->ticks; }

uint16_t servo_read_us(const struct servo *s)
{
    return (uint16_t)((s->ticks + SERVO_TICKS_PER_US / 2u) / SERVO_TICKS_PER_US);
}

uint8_t servo_is_ready(const struct servo *s) { return s->attached && s->ticks != 0u; }
