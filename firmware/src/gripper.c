/* Gripper motion: one segment engine (move, first-move settling, spread phases, dwell) on the
 * 16-bit millisecond clock, the spread state machine, and its events. */
#include "gripper.h"

#include "calib.h"
#include "opaque.h"
#include "snp_messages.h"

void gripper_init(struct gripper *g)
{
    *g = (struct gripper){0};
    g->state = SNP_GRIPPER_STATE_IDLE;
}

uint8_t gripper_busy(const struct gripper *g)
{
    return g->state == SNP_GRIPPER_STATE_MOVING || g->state == SNP_GRIPPER_STATE_SPREAD_OPEN ||
           g->state == SNP_GRIPPER_STATE_SPREAD_DWELL || g->state == SNP_GRIPPER_STATE_SPREAD_CLOSE;
}

/* noinline (measured): inlined by LTO it cost 26 B more */
__attribute__((noinline)) static uint16_t cap_speed(const struct config *c, uint16_t speed)
{
    uint16_t max = config_u16(c, SNP_CONFIG_KEY_MAX_SPEED_MM_S);
    return speed > max ? max : speed;
}

/* A segment from pos to `to` at speed (0: none, pos stays), then a wait of wait_ms. */
/* noinline (measured): inlined by LTO it cost 2 B more */
__attribute__((noinline)) static void segment(struct gripper *g, uint16_t to, uint16_t speed, uint16_t wait_ms)
{
    g->target = to;
    g->seg_speed = speed;
    g->acc = 0;
    g->wait_ms = wait_ms;
}

/* noinline (measured): inlined by LTO it cost 8 B more */
__attribute__((noinline)) static uint16_t sat_add(uint16_t a, uint16_t b)
{
    uint16_t s = (uint16_t)(a + b);
    return s < a ? 0xFFFFu : s;
}

/* The profile brought up to now_ms, one millisecond at a time (speed x 1 ms is speed/100 of
 * 0.01 mm); returns 1 when the segment, wait included, is complete. */
static uint8_t advance(struct gripper *g, uint16_t now_ms)
{
    uint16_t k = (uint16_t)(now_ms - g->last_ms);
    g->last_ms = now_ms;
    g->op_ms = sat_add(g->op_ms, k);
    g->ph_ms = sat_add(g->ph_ms, k);
    uint16_t pos = g->pos, to = g->target;
    uint8_t up = to > pos;
    uint16_t left = up ? (uint16_t)(to - pos) : (uint16_t)(pos - to);
    for (; k != 0u && left != 0u; k--) {
        g->acc += g->seg_speed;
        for (; g->acc >= 100u && left != 0u; left--) {
            g->acc -= 100u;
        }
    }
    g->pos = up ? (uint16_t)(to - left) : (uint16_t)(to + left);
    if (left != 0u) {
        return 0;
    }
    g->wait_ms = g->wait_ms > k ? (uint16_t)(g->wait_ms - k) : 0u;
    return g->wait_ms == 0u;
}

/* noinline: four callers (-30 B) */
__attribute__((noinline)) static uint8_t in_soft_limits(const struct config *c, uint16_t a)
{
    c = OPAQUE(c); /* field access by displacement: see opaque.h (measured) */
    return a >= config_u16(c, SNP_CONFIG_KEY_SOFT_MIN_MM) && a <= config_u16(c, SNP_CONFIG_KEY_SOFT_MAX_MM);
}

/* The state checks of move and spread: BUSY, then BAD_STATE (the spread also needs a known start). */
static uint8_t can_start(const struct gripper *g, const struct config *c, uint8_t need_known)
{
    if (gripper_busy(g)) {
        return SNP_ERR_BUSY;
    }
    return (config_consistent(c) != SNP_ERR_OK || (need_known && !g->known)) ? SNP_ERR_BAD_STATE : SNP_ERR_OK;
}

uint8_t gripper_move(struct gripper *g, const struct config *c, uint16_t aperture, uint16_t speed, uint16_t now_ms)
{
    g = OPAQUE(g); /* field access by displacement: see opaque.h (measured) */
    uint8_t err = can_start(g, c, 0);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (!in_soft_limits(c, aperture) || speed == 0u) {
        return SNP_ERR_OUT_OF_RANGE;
    }
    g->op_ms = 0;
    g->last_ms = now_ms;
    g->state = SNP_GRIPPER_STATE_MOVING;
    if (!g->known) {
        /* Unknown start: command the target at once and allow the servo time to get there. */
        g->known = 1;
        g->pos = aperture;
        segment(g, aperture, 0, GRIPPER_FIRST_MOVE_SETTLE_MS);
        return SNP_ERR_OK;
    }
    segment(g, aperture, cap_speed(c, speed), 0);
    return SNP_ERR_OK;
}


/* noinline (measured): inlined by LTO it cost 16 B more */
__attribute__((noinline)) static void phase_start(struct gripper *g, uint8_t phase, uint8_t state)
{
    g->state = state;
    struct gripper_phase *p = &g->phase[phase];
    p->phase = phase;
    p->aperture = g->pos;
    p->ms = g->op_ms;
    g->ev |= (uint8_t)(GRIPPER_EV_PHASE_OPEN << phase);
    g->ph_ms = 0;
}

uint8_t gripper_spread(struct gripper *g, const struct config *c, uint16_t max_ap, uint16_t open_speed,
                       uint16_t dwell_ms, uint16_t close_ap, uint16_t close_speed, uint16_t now_ms)
{
    g = OPAQUE(g); /* field access by displacement: see opaque.h (measured) */
    uint8_t err = can_start(g, c, 1); /* the spread starts from the current aperture: it must be known */
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (max_ap == 0u) {
        max_ap = config_u16(c, SNP_CONFIG_KEY_SOFT_MAX_MM);
    }
    if (close_ap == 0u) {
        close_ap = config_u16(c, SNP_CONFIG_KEY_SOFT_MIN_MM);
    }
    if (!in_soft_limits(c, max_ap) || !in_soft_limits(c, close_ap) || max_ap < g->pos || close_ap > max_ap ||
        open_speed == 0u || close_speed == 0u) {
        return SNP_ERR_OUT_OF_RANGE;
    }
    g->op_ms = 0;
    g->last_ms = now_ms;
    g->sp_close = close_ap;
    g->sp_close_speed = cap_speed(c, close_speed);
    g->sp_dwell_ms = dwell_ms;
    g->sp.max_reached = g->pos;
    g->sp.reached_max = 0;
    g->sp.phase_ms[0] = g->sp.phase_ms[1] = g->sp.phase_ms[2] = 0;
    phase_start(g, SNP_SPREAD_PHASE_OPEN, SNP_GRIPPER_STATE_SPREAD_OPEN);
    segment(g, max_ap, cap_speed(c, open_speed), 0);
    return SNP_ERR_OK;
}

/* noinline (measured): inlined by LTO it cost 60 B more */
__attribute__((noinline)) static void finish(struct gripper *g, uint8_t reached, uint8_t state)
{
    uint8_t spreading = g->state != SNP_GRIPPER_STATE_MOVING;
    g->state = state;
    g->target = g->pos;
    g->done.aperture = g->sp.final_aperture = g->pos;
    g->done.reached = reached;
    g->done.ms = g->op_ms;
    g->ev |= spreading ? GRIPPER_EV_SPREAD_DONE : GRIPPER_EV_MOVE_DONE;
}

static uint8_t spread_phase_index(uint8_t state)
{
    return (uint8_t)(state - SNP_GRIPPER_STATE_SPREAD_OPEN);
}

/* The profile up to now_ms, written to the servo, with the spread's bookkeeping (the running
 * phase's duration and the widest aperture so far); returns advance()'s verdict. One path for
 * the task and for stop. */
/* noinline: two callers */
__attribute__((noinline)) static uint8_t step(struct gripper *g, const struct config *c, struct servo *s, uint16_t now_ms)
{
    uint8_t seg_done = advance(g, now_ms);
    g->limit = servo_write_ticks(s, calib_ticks(c, g->pos));
    if (g->state != SNP_GRIPPER_STATE_MOVING) {
        g->sp.phase_ms[spread_phase_index(g->state)] = g->ph_ms;
        if (g->pos > g->sp.max_reached) {
            g->sp.max_reached = g->pos;
        }
    }
    return seg_done;
}

void gripper_stop(struct gripper *g, const struct config *c, struct servo *s, uint16_t now_ms)
{
    if (!gripper_busy(g)) {
        if (g->state != SNP_GRIPPER_STATE_FAULTED) {
            g->state = SNP_GRIPPER_STATE_STOPPED;
        }
        return;
    }
    (void)step(g, c, s, now_ms); /* the servo holds the aperture reached at this instant */
    finish(g, 0, SNP_GRIPPER_STATE_STOPPED);
}

void gripper_task(struct gripper *g, const struct config *c, struct servo *s, uint16_t now_ms)
{
    c = OPAQUE(c); /* field access by displacement: see opaque.h (measured) */
    if (!gripper_busy(g) || now_ms == g->last_ms || !step(g, c, s, now_ms)) {
        return;
    }
    switch (g->state) {
    case SNP_GRIPPER_STATE_SPREAD_OPEN:
        g->sp.reached_max = 1;
        phase_start(g, SNP_SPREAD_PHASE_DWELL, SNP_GRIPPER_STATE_SPREAD_DWELL);
        segment(g, g->pos, 0, g->sp_dwell_ms);
        break;
    case SNP_GRIPPER_STATE_SPREAD_DWELL:
        phase_start(g, SNP_SPREAD_PHASE_CLOSE, SNP_GRIPPER_STATE_SPREAD_CLOSE);
        segment(g, g->sp_close, g->sp_close_speed, 0);
        break;
    default: /* MOVING, SPREAD_CLOSE */
        finish(g, 1, SNP_GRIPPER_STATE_IDLE);
        break;
    }
}
