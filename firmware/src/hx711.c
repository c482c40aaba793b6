/* HX711 driver state machine. Bit timing lives in hal_hx711_pulse(); everything here is
 * decisions, so it runs unchanged against the host test's HX711 model. */
#include "hx711.h"
#include "opaque.h"

#include "hal.h"

/* Settling allowed in HX711_WAKING is 4 periods (p4_ms): the datasheet's 400 ms at 10 SPS,
 * 50 ms at 80 SPS after a reset. Every other threshold is a fraction or multiple of it. */
#define HX711_STALE_MS(h) ((uint16_t)((h)->p4_ms * 3u / 8u)) /* 1.5 periods */
/* 4 periods at 10 or 80 SPS (the only rates: the spec's enum), without a division routine */
#define HX711_P4_MS(rate_sps) ((uint16_t)((rate_sps) == 10u ? 400u : 50u))

/* noinline: five callers (-18 B) */
__attribute__((noinline)) static void enter(struct hx711 *h, uint8_t state, uint16_t now_ms)
{
    h->state = state;
    h->t_state_ms = now_ms;
    h->t_last_ms = now_ms;
    h->win_n = 0; /* no sample since: no gap to check */
}

static void wake(struct hx711 *h, uint16_t now_ms)
{
    hal_hx711_sck(0);
    /* after a reset the chip converts at A/128 until our first gain pulses */
    h->discard = h->gain_pulses != 1u;
    enter(h, HX711_WAKING, now_ms);
}

/* h is all zeros (app_init zeroes the app) */
void hx711_init(struct hx711 *h, uint8_t rate_sps, uint8_t gain_pulses, uint16_t now_ms)
{
    hal_hx711_init();
    h->gain_pulses = gain_pulses;
    h->p4_ms = HX711_P4_MS(rate_sps);
    wake(h, now_ms);
}

void hx711_configure(struct hx711 *h, uint8_t rate_sps, uint8_t gain_pulses, uint16_t now_ms)
{
    h = OPAQUE(h); /* field access by displacement: see opaque.h (measured) */
    uint16_t p4_ms = HX711_P4_MS(rate_sps);
    if (gain_pulses != h->gain_pulses) {
        h->gain_pulses = gain_pulses;
        h->discard = 1; /* the conversion now in progress still uses the old gain */
    }
    if (p4_ms != h->p4_ms) {
        h->p4_ms = p4_ms;
        if (h->state == HX711_RUN || h->state == HX711_WAKING) {
            enter(h, HX711_WAKING, now_ms);
        }
    }
}

/* noinline (measured, session 4): -6 B */
__attribute__((noinline)) void hx711_power(struct hx711 *h, uint8_t on, uint16_t now_ms)
{
    h = OPAQUE(h); /* field access by displacement: see opaque.h (measured) */
    if (!on) {
        hal_hx711_sck(1); /* high for > 60 us: the chip powers down */
        enter(h, HX711_OFF, now_ms);
        h->not_ready = h->unplugged = 0;
    } else if (h->state == HX711_OFF) {
        wake(h, now_ms);
    }
}

/* 24 bits MSB first, then the gain pulses that also select the next conversion. */
static uint8_t read_frame(struct hx711 *h, int32_t *out)
{
    uint32_t raw = 0;
    for (uint8_t i = 0; i < 24u; i++) {
        raw = (raw << 1) | hal_hx711_pulse();
    }
    for (uint8_t i = 0; i < h->gain_pulses; i++) {
        (void)hal_hx711_pulse();
    }
    if (raw & 0x800000UL) {
        raw |= 0xFF000000UL;
    }
    *out = (int32_t)raw;
    return hal_hx711_dout(); /* must be high again until the next conversion */
}

static uint8_t check_timeouts(struct hx711 *h, uint16_t now_ms)
{
    h = OPAQUE(h); /* field access by displacement: see opaque.h (measured) */
    uint8_t ev = 0;
    uint16_t quiet = (uint16_t)(now_ms - h->t_last_ms);
    if (h->state == HX711_WAKING) { /* the settling time is allowed on top */
        if (quiet <= h->p4_ms) {
            return 0;
        }
        quiet = (uint16_t)(quiet - h->p4_ms);
    }
    if (!h->not_ready && quiet > h->p4_ms / 2u) { /* 2 periods */
        h->not_ready = 1;
        ev |= HX711_EV_NOT_READY;
    }
    if (!h->unplugged && quiet > HX711_UNPLUG_MS && quiet > h->p4_ms) {
        h->unplugged = 1;
        ev |= HX711_EV_UNPLUGGED;
    }
    if (ev) {
        h->detail = (int32_t)(uint16_t)(now_ms - h->t_last_ms) * 1000; /* settling included */
    }
    return ev;
}

static uint8_t check_timing(struct hx711 *h, uint16_t now_ms)
{
    uint8_t ev = 0;
    if (h->win_n != 0u) { /* a sample since enter(): win_n counts from 1 once there is one */
        uint16_t gap = (uint16_t)(now_ms - h->t_sample_ms);
        if (gap > HX711_STALE_MS(h)) {
            h->detail = (int32_t)gap * 1000;
            ev |= HX711_EV_STALE;
        }
    }
    if (h->win_n == 0u) {
        h->win_t0_ms = now_ms;
    } else if (h->win_n == HX711_RATE_WINDOW) {
        /* mean period off by > 25 %: the window (32 periods) outside 24..40 periods */
        uint16_t span = (uint16_t)(now_ms - h->win_t0_ms);
        if (span < 6u * h->p4_ms || span > 10u * h->p4_ms) {
            h->detail = (int32_t)((uint32_t)span * 125u / 4u); /* span / 32 in us */
            ev |= HX711_EV_RATE;
        }
        h->win_n = 0;
        h->win_t0_ms = now_ms;
    }
    h->win_n++;
    return ev;
}

uint8_t hx711_poll(struct hx711 *h, uint16_t now_ms, uint16_t now_us16)
{
    h = OPAQUE(h); /* field access by displacement: see opaque.h (measured) */
    if (h->state == HX711_OFF) {
        return 0;
    }
    if (h->state == HX711_RESETTING) {
        /* after repeated desyncs retry once per period, not back to back */
        if (h->desync_run >= HX711_DESYNC_FATAL ? (uint16_t)(now_ms - h->t_state_ms) >= h->p4_ms / 4u
                                                : (uint16_t)(now_us16 - h->t_reset_us) >= HX711_RESET_US) {
            uint16_t t_last = h->t_last_ms;
            wake(h, now_ms);
            h->t_last_ms = t_last; /* a reset does not hide a chip that stopped answering */
        }
        return 0;
    }
    if (hal_hx711_dout()) {
        return check_timeouts(h, now_ms);
    }
    int32_t v;
    uint8_t high_after = read_frame(h, &v);
    h->t_last_ms = now_ms;
    h->not_ready = 0;
    h->unplugged = 0;
    if (!high_after) {
        h->desync_run++;
        hal_hx711_sck(1);
        enter(h, HX711_RESETTING, now_ms);
        h->t_reset_us = now_us16;
        h->detail = h->desync_run;
        return (uint8_t)(HX711_EV_DESYNC | (h->desync_run >= HX711_DESYNC_FATAL ? HX711_EV_DESYNC_FATAL : 0u));
    }
    h->desync_run = 0;
    if (h->state == HX711_WAKING) {
        h->state = HX711_RUN;
    }
    if (h->discard) {
        h->discard--;
        return 0;
    }
    uint8_t ev = check_timing(h, now_ms);
    h->value = v;
    h->t_sample_ms = now_ms;
    ev |= HX711_EV_SAMPLE;
    if (v == HX711_SAT_HIGH || v == HX711_SAT_LOW) {
        ev |= HX711_EV_SATURATED;
    }
    return ev;
}
