/* Pile vibrator: PWM duty for a bounded duration, always switched off by the firmware. */
#ifndef SNP_VIBRATOR_H
#define SNP_VIBRATOR_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

struct vibrator {
    int8_t pin;       /* Arduino pin, -1 = none */
    uint8_t duty;     /* 0..255 on the timer; 0: off (1 % is 3) */
    uint8_t ev;       /* vibrate_done pending */
    uint16_t done_ms;   /* vibrate_done as the wire has it: duration, then stopped_early */
    uint8_t done_early;
    uint16_t t0_ms, dur_ms; /* on the 16-bit millisecond clock: durations are <= 60 s */
};

void vibrator_init(struct vibrator *v, int8_t pin);
/* duty_pct 0..100 (checked by the message read); duty 0 or duration 0 is just "off".
 * SNP_ERR_NOT_SUPPORTED without a pin. */
uint8_t vibrator_start(struct vibrator *v, uint8_t duty_pct, uint16_t duration_ms, uint16_t now_ms);
/* Off now; reports vibrate_done(stopped_early) if it was running. Safe to call any time. */
void vibrator_stop(struct vibrator *v, uint16_t now_ms);
void vibrator_task(struct vibrator *v, uint16_t now_ms);

#ifdef __cplusplus
}
#endif

#endif /* SNP_VIBRATOR_H */
