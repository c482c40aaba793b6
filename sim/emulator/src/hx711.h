/* HX711 24-bit load-cell ADC, modelled at the pin level (DOUT, PD_SCK). */
#ifndef SNP_HX711_H
#define SNP_HX711_H

#include <stdbool.h>
#include <stdint.h>

#include <simavr/sim_irq.h>

#include "emu.h"

/* Load cell + ADC: counts = offset + counts_per_g * load_g * gain/128 + drift * t + noise. */
typedef struct hx711_model {
    double offset_counts;
    double counts_per_g;       /* at gain 128, channel A */
    double noise_counts;       /* standard deviation, 0 = noiseless */
    double drift_counts_per_s;
    double channel_b_counts;   /* what channel B (gain 32) reads */
    int rate_sps;              /* 10 or 80, the board's RATE pin */
} hx711_model_t;

typedef enum { HX711_A128 = 1, HX711_B32 = 2, HX711_A64 = 3 } hx711_gain_t; /* = extra pulses */

typedef struct hx711 {
    avr_t *avr;
    avr_irq_t *dout;          /* drives the MCU's input pin */
    hx711_model_t model;
    emu_rng_t rng;
    double load_g;
    bool plugged, powered, ready, sck;
    hx711_gain_t gain;         /* gain/channel of the conversion in progress */
    int settle_left;           /* conversions still settling (not signalled) */
    uint32_t shift;            /* 24-bit word being shifted out */
    int pulses;                /* SCK pulses since data-ready */
    int32_t last_counts;
    uint64_t sck_rise_cycle;
    uint64_t wake_cycle, first_ready_cycle; /* last wake-up, first data-ready after it (0 = none yet) */
    uint64_t conversions, reads, power_downs, desyncs, overwritten;
} hx711_t;

void hx711_init(hx711_t *h, avr_t *avr, emu_pin_t dout, emu_pin_t sck, uint64_t seed);
void hx711_set_plugged(hx711_t *h, bool plugged);
void hx711_set_rate(hx711_t *h, int rate_sps);
/* Wire the chip's RATE input to an MCU pin: high = 80 SPS, low = 10 SPS. */
void hx711_attach_rate_pin(hx711_t *h, emu_pin_t pin);
/* Inside avr_reset() (from the board's io reset hook): re-arm the conversion timer. */
void hx711_rearm(hx711_t *h);
/* After avr_reset() returned: drive DOUT again (the reset zeroed the PIN registers). */
void hx711_drive_pins(hx711_t *h);

#endif
