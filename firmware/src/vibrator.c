/* Vibrator on/off bookkeeping; the PWM is Timer0's (hal_vib_set). */
#include "vibrator.h"

#include "hal.h"
#include "snp_messages.h"

void vibrator_init(struct vibrator *v, int8_t pin)
{
    *v = (struct vibrator){0};
    v->pin = pin;
    hal_vib_set(pin, 0); /* ignores a pin that is no PWM output, -1 (none) included */
}

/* noinline (measured): inlined by LTO it cost 8 B more */
__attribute__((noinline)) static void finish(struct vibrator *v, uint16_t now_ms, uint8_t early)
{
    hal_vib_set(v->pin, 0);
    v->duty = 0;
    v->done_ms = (uint16_t)(now_ms - v->t0_ms); /* <= 60 s + a loop: no wrap */
    v->done_early = early;
    v->ev = 1;
}

void vibrator_stop(struct vibrator *v, uint16_t now_ms)
{
    if (v->duty) {
        finish(v, now_ms, 1);
    } else {
        hal_vib_set(v->pin, 0); /* as in vibrator_init */
    }
}

uint8_t vibrator_start(struct vibrator *v, uint8_t duty_pct, uint16_t duration_ms, uint16_t now_ms)
{
    if (v->pin < 0) {
        return SNP_ERR_NOT_SUPPORTED;
    }
    if (duty_pct > 100u) {
        return SNP_ERR_OUT_OF_RANGE;
    }
    vibrator_stop(v, now_ms); /* off; a running request is superseded: it ends early */
    if (duty_pct == 0u || duration_ms == 0u) {
        return SNP_ERR_OK;
    }
    /* = (pct x 255 + 50) / 100 for 0..100, in 16 bits (pct x 563 + 530 <= 56,830) */
    v->duty = (uint8_t)(2u * duty_pct + (((uint16_t)(duty_pct * 563u) + 530u) >> 10));
    v->t0_ms = now_ms;
    v->dur_ms = duration_ms;
    hal_vib_set(v->pin, v->duty);
    return SNP_ERR_OK;
}

void vibrator_task(struct vibrator *v, uint16_t now_ms)
{
    if (v->duty && (uint16_t)(now_ms - v->t0_ms) >= v->dur_ms) {
        finish(v, now_ms, 0);
    }
}
