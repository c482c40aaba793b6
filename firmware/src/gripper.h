/* Parallel gripper: slew-limited moves and the spread manoeuvre (open -> dwell -> close) as a
 * state machine over time. Apertures are in 0.01 mm (the wire unit), speeds in 0.1 mm/s.
 * The profile is a function of time since the segment start (no accumulated rounding). */
#ifndef SNP_GRIPPER_H
#define SNP_GRIPPER_H

#include <stdint.h>

#include "config.h"
#include "servo.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Start position is unknown after boot: the first move jumps and reports done after this. */
#define GRIPPER_FIRST_MOVE_SETTLE_MS 500u

/* Pending events (bit mask in struct gripper.ev). */
#define GRIPPER_EV_PHASE_OPEN 0x01u /* bit (1 << phase) for phase OPEN, DWELL, CLOSE */
#define GRIPPER_EV_PHASE_DWELL 0x02u
#define GRIPPER_EV_PHASE_CLOSE 0x04u
#define GRIPPER_EV_SPREAD_DONE 0x08u
#define GRIPPER_EV_MOVE_DONE 0x10u

/* The event payloads as the wire has them (little-endian, packed: sizes asserted in events.c),
 * so that each event goes out as one block of bytes. ms: a duration or elapsed time, saturating. */
struct __attribute__((packed)) gripper_done { /* move_done (the pulse is the pong's: protocol 3) */
    uint16_t aperture; /* 0.01 mm */
    uint8_t reached;
    uint16_t ms;
};
struct __attribute__((packed)) gripper_phase { /* spread_phase_event */
    uint8_t phase;
    uint16_t aperture;
    uint16_t ms;
};
struct __attribute__((packed)) gripper_spread_done { /* spread_done */
    uint16_t max_reached;
    uint16_t final_aperture;
    uint8_t reached_max;
    uint16_t phase_ms[3]; /* open, dwell, close */
};

/* One segment engine for every motion: a segment moves pos to target at seg_speed (whole ms of
 * the 16-bit clock, speed x ms / 100 in 0.01 mm: exact, no accumulated rounding), then waits
 * wait_ms (the first move's settling, the spread's dwell). */
struct gripper {
    struct gripper_spread_done sp;
    uint8_t known; /* a pulse has been commanded since boot */
    uint8_t state; /* SNP_GRIPPER_STATE_* */
    uint8_t limit; /* the last servo write was clamped */
    uint8_t ev;    /* GRIPPER_EV_* pending */
    uint16_t pos, target;
    uint16_t seg_speed; /* 0.1 mm/s */
    uint16_t acc;       /* speed x ms not yet a whole 0.01 mm (< 100 between steps) */
    uint16_t wait_ms;   /* left of the segment's wait once pos == target */
    uint16_t last_ms;   /* clock of the last advance */
    uint16_t op_ms, ph_ms; /* elapsed in the move/spread and in its phase, saturating */
    uint16_t sp_close, sp_close_speed, sp_dwell_ms;
    struct gripper_done done;     /* also kept for a spread */
    struct gripper_phase phase[3];
};

void gripper_init(struct gripper *g);
uint8_t gripper_busy(const struct gripper *g);
/* Commands return SNP_ERR_OK or the NAK code; on any error nothing moves. */
uint8_t gripper_move(struct gripper *g, const struct config *c, uint16_t aperture, uint16_t speed, uint16_t now_ms);
uint8_t gripper_spread(struct gripper *g, const struct config *c, uint16_t max_ap, uint16_t open_speed,
                       uint16_t dwell_ms, uint16_t close_ap, uint16_t close_speed, uint16_t now_ms);
/* Halt at once holding the current aperture; reports the interrupted move/spread as not reached. */
void gripper_stop(struct gripper *g, const struct config *c, struct servo *s, uint16_t now_ms);
/* Advance the profile once per millisecond of now_ms and write the servo on change; call every loop. */
void gripper_task(struct gripper *g, const struct config *c, struct servo *s, uint16_t now_ms);

#ifdef __cplusplus
}
#endif

#endif /* SNP_GRIPPER_H */
