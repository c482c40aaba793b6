/* HX711 24-bit load-cell ADC, non-blocking: hx711_poll() is called from the main loop, looks at
 * DOUT once, and only when a conversion is ready clocks 24 data bits plus 1-3 gain pulses
 * (about 60 us in all, interrupts enabled between pulses). Checks: desync (DOUT must be high
 * after the gain pulses), late/missed conversions, no data-ready (not ready / unplugged),
 * saturation, observed rate vs configured rate. Power down/up is non-blocking as well. */
#ifndef SNP_HX711_H
#define SNP_HX711_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HX711_OFF 0u       /* powered down: SCK held high */
#define HX711_RESETTING 1u /* SCK high for >= HX711_RESET_US to reset a desynced chip */
#define HX711_WAKING 2u    /* SCK low, output settling after power-up or a rate change */
#define HX711_RUN 3u

#define HX711_RESET_US 100u      /* > 60 us power-down threshold */
#define HX711_DESYNC_FATAL 3u    /* consecutive desyncs before the latched fault */
#define HX711_RATE_WINDOW 32u    /* samples per observed-rate check */
/* No data-ready for this long (after settling) and for 4 periods is an unplugged HX711: "a few
 * sample periods", 12 at 80 SPS, 4 (400 ms) at 10 SPS, where 150 ms alone would latch the fault
 * on one late conversion. */
#define HX711_UNPLUG_MS 150u

#define HX711_SAT_HIGH 0x7FFFFFL
#define HX711_SAT_LOW (-0x800000L)

/* hx711_poll() result bits. The five fault bits are 1 << their SNP_FAULT_CODE_* (the app
 * raises them in one loop); h->detail is the fault detail of all but SATURATED (h->value). */
#define HX711_EV_NOT_READY 0x01u    /* no data-ready for 2 periods (entered); detail = time without data, us */
#define HX711_EV_UNPLUGGED 0x02u    /* no data-ready for HX711_UNPLUG_MS (entered); detail as NOT_READY */
#define HX711_EV_DESYNC_FATAL 0x04u /* HX711_DESYNC_FATAL in a row; detail = desyncs in a row */
#define HX711_EV_SATURATED 0x08u    /* the sample is at full scale */
#define HX711_EV_STALE 0x10u        /* gap since the previous sample > 1.5 periods; detail = gap us */
#define HX711_EV_SAMPLE 0x20u       /* h->value holds a new sample, taken at this poll */
#define HX711_EV_DESYNC 0x40u       /* DOUT low after the gain pulses: sample dropped, chip reset */
#define HX711_EV_RATE 0x80u         /* mean period over the window off by > 25 %; detail = mean us */
#define HX711_EV_FAULTS 0x1Fu

/* Times on the 16-bit millisecond clock (wrap-safe differences; the longest span, the unplug
 * timeout, is <= 10 s), except the 100 us reset hold on the low 16 bits of the us clock. */
struct hx711 { /* member order measured on the image (-8 B) */
    int32_t value;
    uint8_t gain_pulses; /* 1 = A/128, 2 = B/32, 3 = A/64 */
    uint8_t discard;     /* samples still to drop (taken at an old gain) */
    uint8_t desync_run;
    uint8_t not_ready, unplugged; /* conditions currently raised */
    uint8_t win_n;       /* samples in the rate window, from 1; 0: none since enter() */
    uint8_t state;
    uint16_t p4_ms;      /* 4 sample periods: 50 ms at 80 SPS, 400 ms at 10 SPS */
    uint16_t t_state_ms; /* entry into the current state */
    uint16_t t_last_ms;  /* last data-ready */
    uint16_t win_t0_ms;
    uint16_t t_sample_ms;
    uint16_t t_reset_us; /* low 16 bits of the us clock at a desync reset */
    int32_t detail;      /* of the fault events (see above); times in us with ms resolution */
};

/* rate_sps: 10 or 80 (the spec's hx711_rate; anything else counts as 80). */
/* h must be all zeros (app_init zeroes the whole app once). */
void hx711_init(struct hx711 *h, uint8_t rate_sps, uint8_t gain_pulses, uint16_t now_ms);
/* Rate (10 or 80) and gain for the following conversions; a gain change drops one sample, a
 * rate change restarts settling. */
void hx711_configure(struct hx711 *h, uint8_t rate_sps, uint8_t gain_pulses, uint16_t now_ms);
void hx711_power(struct hx711 *h, uint8_t on, uint16_t now_ms);
/* now_us16: the low 16 bits of the us clock (for the reset hold only). */
uint8_t hx711_poll(struct hx711 *h, uint16_t now_ms, uint16_t now_us16);

#ifdef __cplusplus
}
#endif

#endif /* SNP_HX711_H */
