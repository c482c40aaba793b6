/* Board-to-host traffic other than replies, in priority order: the boot announce first, then
 * faults, gripper events, vibrator, tare result, config saved, sample batches. (The board's
 * heartbeat is the pong to the host's ping since protocol 2.) Each
 * source keeps its event pending until the UART ring has room, so nothing waits and nothing is
 * lost except samples (counted by the index gap). */
#include "app.h"

#include <stddef.h>

#include "calib.h"
#include "hal.h"
#include "opaque.h"
#include "rom.h"

static uint8_t send_announce(struct app *a)
{
    if (hal_uart_tx_free() < 16u) {
        return 0;
    }
    hal_uart_tx_put(0, 0u); /* a delimiter: ends any frame a reset cut short on the host side */
    hal_uart_tx_commit(1);
    (void)link_begin(SNP_MSG_ANNOUNCE, SNP_MSG_ANNOUNCE_MIN_LEN); /* fits: checked above */
    link_u8(a->reset_flags);
    link_u8(SNP_PROTOCOL_VERSION);
    link_u32(SNP_SCHEMA_HASH);
    link_end();
    return 1;
}

/* One frame whose payload is n bytes of memory (a struct laid out as the wire has it). */
/* noinline: four callers */
__attribute__((noinline)) static uint8_t send_block(uint8_t id, const void *p, uint8_t n)
{
    if (!link_begin(id, n)) {
        return 0;
    }
    link_bytes(p, n);
    link_end();
    return 1;
}

_Static_assert(sizeof(struct fault_event) == SNP_MSG_FAULT_MIN_LEN, "fault: the event as the wire has it");

/* The queued fault events, oldest first; 0 when the ring has no room for the next one. */
static uint8_t send_faults(struct app *a)
{
    for (struct fault_event *e; (e = fault_peek(&a->faults)) != 0;) {
        e->faults = a->faults.active; /* the mask now, not when raised */
        if (!send_block(SNP_MSG_FAULT, e, sizeof *e)) {
            return 0;
        }
        fault_pop(OPAQUE(&a->faults));
    }
    return 1;
}

_Static_assert(sizeof(struct gripper_done) == SNP_MSG_MOVE_DONE_MIN_LEN &&
                   sizeof(struct gripper_phase) == SNP_MSG_SPREAD_PHASE_EVENT_MIN_LEN &&
                   sizeof(struct gripper_spread_done) == SNP_MSG_SPREAD_DONE_MIN_LEN,
               "gripper event structs are the wire payloads");
_Static_assert(offsetof(struct vibrator, done_early) == offsetof(struct vibrator, done_ms) + 2u &&
                   SNP_MSG_VIBRATE_DONE_MIN_LEN == 3u,
               "vibrate_done is done_ms, done_early");
_Static_assert(SNP_MSG_TARE_DONE_MIN_LEN == 7u && SNP_MSG_CONFIG_SAVED_MIN_LEN == 0u &&
                   offsetof(struct scale, res_value) == offsetof(struct scale, op_status) + 1u &&
                   offsetof(struct scale, res_n) == offsetof(struct scale, op_status) + 5u,
               "tare_done = status, i32 value, n_samples; config_saved has no payload");

/* The events that are one block of struct app's bytes, in sending order: gripper (spread
 * phases, spread_done, move_done), vibrator, tare result, config saved. A row's event is due
 * while its bit is set in its flag byte, which is cleared once the frame is out. */
#define EV(flag, bit, id, field) \
    {offsetof(struct app, flag), offsetof(struct app, field), bit, SNP_MSG_##id, SNP_MSG_##id##_MIN_LEN}
static const struct block_event {
    uint16_t flag, at;
    uint8_t bit, id, len;
} block_events[] ROM = {
    EV(grip.ev, GRIPPER_EV_PHASE_OPEN, SPREAD_PHASE_EVENT, grip.phase[0]),
    EV(grip.ev, GRIPPER_EV_PHASE_DWELL, SPREAD_PHASE_EVENT, grip.phase[1]),
    EV(grip.ev, GRIPPER_EV_PHASE_CLOSE, SPREAD_PHASE_EVENT, grip.phase[2]),
    EV(grip.ev, GRIPPER_EV_SPREAD_DONE, SPREAD_DONE, grip.sp),
    EV(grip.ev, GRIPPER_EV_MOVE_DONE, MOVE_DONE, grip.done),
    EV(vib.ev, 1u, VIBRATE_DONE, vib.done_ms),
    EV(tare_due, 1u, TARE_DONE, scale.op_status),
    EV(saved_due, 1u, CONFIG_SAVED, saved_due), /* no payload */
};
#undef EV
#define BLOCK_EVENTS (sizeof block_events / sizeof block_events[0])

static uint8_t send_block_events(struct app *a)
{
    for (const struct block_event *e = block_events; e != block_events + BLOCK_EVENTS; e++) {
        uint8_t *flag = (uint8_t *)a + rom_read_word(&e->flag);
        uint8_t bit = rom_read_byte(&e->bit);
        if (!(*flag & bit)) {
            continue;
        }
        if (!send_block(rom_read_byte(&e->id), (const uint8_t *)a + rom_read_word(&e->at), rom_read_byte(&e->len))) {
            return 0;
        }
        *flag &= (uint8_t)~bit;
    }
    return 1;
}

/* sample_batch straight from the scale's buffer, which already holds the samples as the wire
 * has them (24-bit little-endian). Same bytes as snp_pack_sample_batch (tests/device decode them). */
_Static_assert(SNP_MSG_SAMPLE_BATCH_MIN_LEN == 8u + 3u && SNP_MSG_SAMPLE_BATCH_MAX_LEN >= 8u + 3u * SCALE_BATCH_MAX,
               "sample_batch is u32 first_index, u32 t_us, then i24 samples");

_Static_assert(offsetof(struct scale, first_t_us) == offsetof(struct scale, first_index) + 4u &&
                   offsetof(struct scale, buf) == offsetof(struct scale, first_index) + 8u,
               "sample_batch is first_index, t_us, samples");

static uint8_t send_batch(struct app *a)
{
    struct scale *s = OPAQUE(&a->scale);
    if (!scale_batch_ready(s)) {
        return 1;
    }
    if (!send_block(SNP_MSG_SAMPLE_BATCH, &s->first_index, (uint8_t)(8u + 3u * s->count))) {
        return 0;
    }
    scale_batch_sent(s);
    return 1;
}

void app_send_events(struct app *a)
{
    if (!a->announced) { /* 0 after boot: the zeroed app is due to announce */
        if (!send_announce(a)) {
            return;
        }
        a->announced = 1;
    }
    if (send_faults(a) && send_block_events(a)) {
        (void)send_batch(a);
    }
}
