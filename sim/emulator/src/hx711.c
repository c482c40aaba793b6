/* HX711 behaviour (datasheet rev 2.0):
 * - a conversion completes every 1/rate s; DOUT goes low when data is ready;
 * - each SCK rising edge shifts out the next bit, MSB first, 24-bit two's complement;
 * - pulses 25..27 select the gain/channel of the NEXT conversion (25 = A128,
 *   26 = B32, 27 = A64) and DOUT returns high at the 25th;
 * - SCK high for more than 60 us powers the chip down; SCK low wakes it, reset to A128;
 * - after wake-up or a gain change the output settles for 4 conversions (not signalled). */
#include <math.h>
#include <simavr/avr_ioport.h>
#include <simavr/sim_cycle_timers.h>

#include "hx711.h"

#define HX711_PD_US 60.0
#define HX711_SETTLE_CONVERSIONS 4

static avr_cycle_count_t conversion_done(avr_t *avr, avr_cycle_count_t when, void *param);
static avr_cycle_count_t power_down_check(avr_t *avr, avr_cycle_count_t when, void *param);

static uint64_t period_cycles(const hx711_t *h)
{
    return (uint64_t)h->avr->frequency / (uint64_t)(h->model.rate_sps > 0 ? h->model.rate_sps : 10);
}

static void set_dout(hx711_t *h, int level)
{
    /* Written through every time: avr_reset() zeroes the PIN registers without telling
     * the pin IRQ, whose filter would then swallow a raise to the value it still holds. */
    h->dout->value = level ? 0 : 1;
    avr_raise_irq(h->dout, level ? 1 : 0);
}

static int32_t model_counts(hx711_t *h)
{
    const hx711_model_t *m = &h->model;
    double t_s = (double)h->avr->cycle / (double)h->avr->frequency;
    double v;
    if (h->gain == HX711_B32) {
        v = m->channel_b_counts;
    } else {
        double scale = h->gain == HX711_A64 ? 0.5 : 1.0;
        v = (m->offset_counts + m->counts_per_g * h->load_g + m->drift_counts_per_s * t_s) * scale;
    }
    if (m->noise_counts > 0) {
        v += m->noise_counts * emu_rng_gauss(&h->rng);
    }
    v = nearbyint(v);
    if (v > 8388607.0) {
        v = 8388607.0; /* the chip saturates at 0x7FFFFF / 0x800000 */
    } else if (v < -8388608.0) {
        v = -8388608.0;
    }
    return (int32_t)v;
}

static void start_conversions(hx711_t *h)
{
    h->ready = false;
    h->pulses = 0;
    h->settle_left = HX711_SETTLE_CONVERSIONS - 1;
    set_dout(h, 1);
    avr_cycle_timer_cancel(h->avr, conversion_done, h);
    avr_cycle_timer_register(h->avr, period_cycles(h), conversion_done, h);
}

static void stop_conversions(hx711_t *h)
{
    avr_cycle_timer_cancel(h->avr, conversion_done, h);
    avr_cycle_timer_cancel(h->avr, power_down_check, h);
    h->ready = false;
    set_dout(h, 1);
}

static avr_cycle_count_t conversion_done(avr_t *avr, avr_cycle_count_t when, void *param)
{
    hx711_t *h = param;
    (void)avr;
    if (!h->plugged || !h->powered) {
        return 0;
    }
    /* The pulse count of the last read picks the gain of this conversion onwards. */
    if (h->pulses >= 25) {
        hx711_gain_t g = h->pulses == 26 ? HX711_B32 : h->pulses >= 27 ? HX711_A64 : HX711_A128;
        if (h->pulses > 27) {
            h->desyncs++;
        }
        if (g != h->gain) {
            h->gain = g;
            h->settle_left = HX711_SETTLE_CONVERSIONS - 1;
        }
    }
    if (h->pulses > 0 && h->pulses < 25) {
        /* A read is under way (data bits or the gain pulse still to come): keep the word. */
        return when + period_cycles(h);
    }
    h->conversions++;
    if (h->settle_left > 0) {
        h->settle_left--;
        return when + period_cycles(h);
    }
    if (h->ready) {
        h->overwritten++; /* the MCU missed the previous sample */
    }
    h->last_counts = model_counts(h);
    h->shift = (uint32_t)h->last_counts & 0xFFFFFFu;
    h->pulses = 0;
    h->ready = true;
    if (h->first_ready_cycle == 0) {
        h->first_ready_cycle = when;
    }
    set_dout(h, 0);
    return when + period_cycles(h);
}

static avr_cycle_count_t power_down_check(avr_t *avr, avr_cycle_count_t when, void *param)
{
    hx711_t *h = param;
    (void)avr;
    (void)when;
    if (h->sck && h->powered) {
        h->powered = false;
        h->power_downs++;
        stop_conversions(h);
    }
    return 0;
}

static void sck_changed(struct avr_irq_t *irq, uint32_t value, void *param)
{
    hx711_t *h = param;
    (void)irq;
    bool high = value != 0;
    if (high == h->sck) {
        return;
    }
    h->sck = high;
    if (!h->plugged) {
        return;
    }
    if (high) {
        h->sck_rise_cycle = h->avr->cycle;
        avr_cycle_timer_cancel(h->avr, power_down_check, h);
        avr_cycle_timer_register_usec(h->avr, (uint32_t)HX711_PD_US, power_down_check, h);
        if (!h->powered) {
            return;
        }
        if (!h->ready && h->pulses == 0) {
            h->desyncs++; /* clocked with no data ready */
            return;
        }
        if (h->pulses < 24) {
            set_dout(h, (h->shift >> (23 - h->pulses)) & 1u);
        } else {
            set_dout(h, 1);
        }
        h->pulses++;
        if (h->pulses == 24) {
            h->reads++;
        }
    } else {
        avr_cycle_timer_cancel(h->avr, power_down_check, h);
        if (!h->powered) {
            h->powered = true; /* wake-up: reset to channel A, gain 128 */
            h->gain = HX711_A128;
            h->wake_cycle = h->avr->cycle;
            h->first_ready_cycle = 0;
            start_conversions(h);
            return;
        }
        if (h->pulses >= 24) {
            h->ready = false;
        }
    }
}

void hx711_init(hx711_t *h, avr_t *avr, emu_pin_t dout, emu_pin_t sck, uint64_t seed)
{
    h->avr = avr;
    h->dout = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(dout.port), dout.bit);
    avr_irq_t *sck_irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(sck.port), sck.bit);
    avr_irq_register_notify(sck_irq, sck_changed, h);
    emu_rng_seed(&h->rng, seed);
    h->plugged = true;
    h->powered = true;
    h->sck = false;
    h->gain = HX711_A128;
    start_conversions(h);
}

void hx711_set_plugged(hx711_t *h, bool plugged)
{
    if (plugged == h->plugged) {
        return;
    }
    h->plugged = plugged;
    if (!plugged) {
        stop_conversions(h); /* DOUT floats: the MCU's pull-up reads high */
    } else {
        h->powered = true;
        h->gain = HX711_A128;
        start_conversions(h);
    }
}

void hx711_set_rate(hx711_t *h, int rate_sps)
{
    h->model.rate_sps = rate_sps == 80 ? 80 : 10;
    if (h->plugged && h->powered) {
        start_conversions(h);
    }
}

void hx711_rearm(hx711_t *h)
{
    /* The chip itself is not reset, but avr_reset() drops every cycle timer. */
    h->sck = false;
    if (h->plugged && h->powered) {
        avr_cycle_timer_cancel(h->avr, conversion_done, h);
        avr_cycle_timer_register(h->avr, period_cycles(h), conversion_done, h);
    }
}

void hx711_drive_pins(hx711_t *h)
{
    set_dout(h, h->plugged && h->powered && h->ready ? 0 : 1);
}

static void rate_changed(struct avr_irq_t *irq, uint32_t value, void *param)
{
    hx711_t *h = param;
    (void)irq;
    int rate = value ? 80 : 10;
    if (rate != h->model.rate_sps) {
        hx711_set_rate(h, rate);
    }
}

void hx711_attach_rate_pin(hx711_t *h, emu_pin_t pin)
{
    avr_irq_t *irq = avr_io_getirq(h->avr, AVR_IOCTL_IOPORT_GETIRQ(pin.port), pin.bit);
    avr_irq_register_notify(irq, rate_changed, h);
}
