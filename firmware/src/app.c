/* Boot sequence, the main loop's task order, HX711 fault mapping, heartbeat watch, safe state. */
#include "app.h"

#include "calib.h"
#include "hal.h"
#include "opaque.h"

/* fault_raise at the loop's time. Out of line: each call passing now_us itself cost ~12 bytes
 * of flash, at a dozen call sites. */
static __attribute__((noinline)) void raise(struct app *a, uint8_t code, uint8_t latch, int32_t detail)
{
    a = OPAQUE(a); /* field access by displacement: see opaque.h (measured) */
    fault_raise(&a->faults, code, latch, detail, a->now_us);
}

/* A boot-time cause: reported once (latched if it latches), not present any more. */
static void boot_fault(struct app *a, uint8_t code, uint8_t latch, int32_t detail)
{
    raise(a, code, latch, detail);
    fault_resolve(&a->faults, code);
}

void app_apply_config(struct app *a, uint8_t key)
{
    const struct config *c = &a->cfg;
    switch (key) {
    case SNP_CONFIG_KEY_PULSE_MIN_US:
    case SNP_CONFIG_KEY_PULSE_MAX_US:
        servo_attach(&a->servo, config_u16(c, SNP_CONFIG_KEY_PULSE_MIN_US), config_u16(c, SNP_CONFIG_KEY_PULSE_MAX_US));
        break;
    case SNP_CONFIG_KEY_VIBRATOR_PIN:
        /* A run on the old pin ends early and stays reported (vibrator_init would clear its
         * pending vibrate_done); the new pin starts low. */
        vibrator_stop(&a->vib, a->now_ms);
        a->vib.pin = (int8_t)c->v[SNP_CONFIG_KEY_VIBRATOR_PIN];
        hal_vib_set(a->vib.pin, 0);
        break;
    default:
        break; /* others are read where used; BAUD_RATE at the next boot */
    }
}

void app_apply_all_config(struct app *a)
{
    for (uint8_t k = 0; k < SNP_CONFIG_KEY_COUNT; k++) {
        app_apply_config(a, k);
    }
}

void app_init(struct app *a)
{
    *a = (struct app){0};
    a->reset_flags = hal_reset_flags();
    a->config_status = config_load(&a->cfg);
    hal_uart_init((uint32_t)a->cfg.v[SNP_CONFIG_KEY_BAUD_RATE]);
    a->now_us = hal_micros();
    /* *a is all zeros: the faults, gripper (IDLE) and servo need no init of their own */
    _Static_assert(SNP_GRIPPER_STATE_IDLE == 0u, "a zeroed gripper is idle");
    link_init(&a->link);
    /* the zeroed scale is an initialised one: batch_n is set by scale_start before any batch */
    hx711_init(OPAQUE(&a->hx), APP_BOOT_RATE(&a->cfg), SNP_HX711_GAIN_A128, 0 /* now_ms */);
    app_apply_all_config(a); /* servo limits, vibrator pin */
    a->ms_base_us = (uint16_t)a->now_us;

    /* Boot report: reset cause and config state become fault events (after the announce). */
    if (a->reset_flags & SNP_RESET_FLAGS_WATCHDOG) {
        boot_fault(a, SNP_FAULT_CODE_WATCHDOG_RESET, 1, a->reset_flags);
    }
    /* BORF is also set at power-on on many parts: a brown-out only without PORF. */
    if ((a->reset_flags & SNP_RESET_FLAGS_BROWN_OUT) && !(a->reset_flags & SNP_RESET_FLAGS_POWER_ON)) {
        boot_fault(a, SNP_FAULT_CODE_BROWNOUT_RESET, 1, a->reset_flags);
    }
    if (a->config_status != CONFIG_LOAD_OK) {
        /* an erased EEPROM is a fresh board, not a fault: reported, not latched */
        boot_fault(a, SNP_FAULT_CODE_CONFIG_CORRUPT, a->config_status != CONFIG_LOAD_BLANK, a->config_status);
    }
    hal_wdt_start();
}

void app_halt(struct app *a)
{
    vibrator_stop(&a->vib, a->now_ms);
    gripper_stop(&a->grip, &a->cfg, &a->servo, a->now_ms);
    if (a->safe) {
        a->grip.state = SNP_GRIPPER_STATE_FAULTED;
    }
}

void app_enter_safe_state(struct app *a)
{
    a->safe = 1;
    app_halt(a);
}

_Static_assert(HX711_EV_NOT_READY == SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_NOT_READY) &&
                   HX711_EV_UNPLUGGED == SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_UNPLUGGED) &&
                   HX711_EV_DESYNC_FATAL == SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_DESYNC) &&
                   HX711_EV_SATURATED == SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_SATURATED) &&
                   HX711_EV_STALE == SNP_FAULT_BIT(SNP_FAULT_CODE_STALE_SAMPLE),
               "HX711 fault events are their fault codes' bits");
_Static_assert((SNP_FAULT_LATCHING_MASK & HX711_EV_FAULTS) ==
                   (SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_UNPLUGGED) | SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_DESYNC)),
               "of the HX711 faults the spec latches UNPLUGGED and DESYNC only");

static void scale_task(struct app *a)
{
    uint8_t ev = hx711_poll(OPAQUE(&a->hx), a->now_ms, (uint16_t)a->now_us);
    struct faults *f = &a->faults;
    if (ev & HX711_EV_SAMPLE) {
        fault_resolve_mask(f, SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_NOT_READY) | SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_UNPLUGGED) |
                                  SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_DESYNC) |
                                  (~ev & HX711_EV_SATURATED) | /* the bit is the fault's (asserted above) */
                                  (!(ev & (HX711_EV_STALE | HX711_EV_RATE)) && a->hx.win_n == 1u
                                       ? SNP_FAULT_BIT(SNP_FAULT_CODE_STALE_SAMPLE) /* a clean rate window clears it */
                                       : 0u));
        struct scale *sc = OPAQUE(&a->scale);
        if (scale_sample(sc, a->hx.value, a->now_us, (ev & HX711_EV_SATURATED) != 0u)) { /* sampled at this loop */
            if (sc->op_status == SNP_ERR_OK) {
                /* the new offset, in RAM only (EEPROM wear): config_save persists it */
                a->cfg.v[SNP_CONFIG_KEY_LOADCELL_OFFSET_COUNTS] = sc->res_value;
            }
            a->tare_due = 1;
        }
    }
    /* the fault events, in code order (the exclusive groups: no data; desync; sample, stale) */
    uint8_t codes = (uint8_t)((ev & HX711_EV_FAULTS) | ((ev & HX711_EV_RATE) ? HX711_EV_STALE : 0u));
    for (uint8_t code = 0; codes != 0u; code++, codes >>= 1) {
        if (codes & 1u) {
            /* latch = 1: of these codes the spec latches only UNPLUGGED and DESYNC (asserted above) */
            raise(a, code, 1, code == SNP_FAULT_CODE_HX711_SATURATED ? a->hx.value : a->hx.detail);
        }
    }
    if (ev & (HX711_EV_UNPLUGGED | HX711_EV_DESYNC_FATAL)) {
        if (scale_abort(&a->scale, SNP_ERR_FAULTED)) {
            a->tare_due = 1;
        }
    }
}

static void heartbeat_watch(struct app *a)
{
    uint16_t timeout_ms = config_u16(&a->cfg, SNP_CONFIG_KEY_HEARTBEAT_TIMEOUT_S);
    uint16_t quiet_ms = (uint16_t)(a->now_ms - a->host_seen_ms); /* timeout <= 60 s: no wrap before it */
    if (a->hb_armed && timeout_ms != 0u && quiet_ms > timeout_ms) {
        raise(a, SNP_FAULT_CODE_HEARTBEAT_LOSS, 1, quiet_ms);
    }
}

/* noinline (called once): out of app_poll its register pressure is its own (measured) */
__attribute__((noinline)) static void rx_task(struct app *a)
{
    /* A reply must always fit: leave bytes in the UART ring until there is room. */
    while (hal_uart_tx_free() >= LINK_REPLY_ROOM) {
        int16_t c = hal_uart_getc();
        if (c < 0) {
            break;
        }
        snp_frame_t fr;
        snp_dec_status_t st = snp_decoder_feed(OPAQUE(&a->link.dec), (uint8_t)c, &fr);
        if (st == SNP_DEC_FRAME) {
            app_handle_frame(a, &fr);
        } else if (st == SNP_DEC_ERROR && snp_rx_seq_on_error(&a->link.rx)) {
            link_send_nak(&a->link, a->link.rx.expected, fr.error); /* seq unknown: the awaited one */
        }
    }
}

void app_poll(struct app *a)
{
    hal_wdt_kick();
    uint32_t now_us = hal_micros(); /* a register copy: a->now_us would be reloaded after each call */
    a->now_us = now_us;
    /* whole milliseconds since the last count: exact and wrap-safe (the us clock wraps at 2^32,
     * which is no multiple of 1000). On the low 16 bits of the us clock (2^32 is a multiple of
     * 2^16), which is exact while one loop takes < 65 ms; nothing in it waits (< 1 ms). */
    while ((uint16_t)((uint16_t)now_us - a->ms_base_us) >= 1000u) {
        a->ms_base_us += 1000u;
        a->now_ms++;
    }
    scale_task(a);
    gripper_task(OPAQUE(&a->grip), &a->cfg, &a->servo, a->now_ms);
    if (a->grip.limit) {
        raise(a, SNP_FAULT_CODE_LIMIT_HIT, 0, a->servo.ticks);
    } else {
        fault_resolve(&a->faults, SNP_FAULT_CODE_LIMIT_HIT);
    }
    vibrator_task(&a->vib, a->now_ms);
    heartbeat_watch(a);
    if (fault_safe_state(&a->faults)) {
        if (!a->safe) {
            app_enter_safe_state(a);
        }
    } else if (a->safe) {
        a->safe = 0;
        a->grip.state = SNP_GRIPPER_STATE_STOPPED;
    }
    if (config_save_poll(OPAQUE(&a->writer), &a->cfg)) {
        a->saved_due = 1; /* the image is in EEPROM: config_saved */
    }
    rx_task(a);
    app_send_events(a);
    /* LED: steady on while faulted, 1 Hz blink otherwise. */
    hal_led(a->safe || ((uint8_t)(a->now_ms >> 8) & 0x02u)); /* bit 9: 1.024 s period */
}
