/* The firmware as one object: every driver's state in its own struct, the config, the link.
 * app_poll() is the whole main loop body; it never waits. */
#ifndef SNP_APP_H
#define SNP_APP_H

#include <stdint.h>

#include "config.h"
#include "fault.h"
#include "gripper.h"
#include "hx711.h"
#include "link.h"
#include "scale.h"
#include "servo.h"
#include "vibrator.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FW_MAJOR 1u
#define FW_MINOR 0u
#define FW_PATCH 0u

#define APP_BOOT_RATE(c) ((uint8_t)(config_u16((c), SNP_CONFIG_KEY_HX711_RATE_SPS) <= 10u ? 10u : 80u))

/* Member order measured on the image (-50 B vs. the order of the tasks; searched again in
 * session 3, -32 B): code that reaches the app through a pointer gets ldd/std only within 63
 * bytes of it. */
struct app {
    struct vibrator vib;
    struct servo servo;
    uint32_t now_us;
    uint16_t ms_base_us;   /* low 16 bits of the board time of the last whole ms counted into now_ms */
    uint16_t now_ms;       /* 16-bit millisecond clock for timeouts (wrap-safe differences) */
    uint16_t host_seen_ms;
    uint8_t reset_flags;
    uint8_t config_status;  /* CONFIG_LOAD_* at boot */
    uint8_t announced;      /* the boot announce is out */
    uint8_t safe;           /* safe state entered for the current latched faults */
    uint8_t tare_due;       /* tare_done to send */
    uint8_t saved_due;      /* config_saved to send (a config_save's image is in EEPROM) */
    uint8_t hb_armed;       /* host heartbeat monitored (after identify) */
    struct config_writer writer;
    struct gripper grip;
    struct hx711 hx;
    struct faults faults;
    struct config cfg;
    struct scale scale;
    struct link link;
};

void app_init(struct app *a);
void app_poll(struct app *a);

/* Internal pieces, separate files. */
void app_handle_frame(struct app *a, const snp_frame_t *f);  /* commands.c */
void app_send_events(struct app *a);                         /* events.c */
void app_apply_config(struct app *a, uint8_t key);           /* app.c */
void app_apply_all_config(struct app *a);                    /* app.c: every key, as at boot */
void app_enter_safe_state(struct app *a);                    /* app.c */
/* Vibrator off, motion halted holding position (FAULTED in the safe state): stop's action. */
void app_halt(struct app *a);                                /* app.c */

#ifdef __cplusplus
}
#endif

#endif /* SNP_APP_H */
