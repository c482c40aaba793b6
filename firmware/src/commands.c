/* Host commands: one small handler per message, registered in the table at the bottom, and
 * the dispatcher that applies the link rules (identify first, execute each seq once, answer
 * duplicates from the verdict history, validate before anything moves). */
#include "app.h"

#include "board.h"
#include "calib.h"
#include "hal.h"
#include "opaque.h"
#include "rom.h"

#define CMD_REPLIED 0xFEu /* the handler sent its own reply */

static uint8_t cmd_identify(struct app *a, const snp_frame_t *f)
{
    a = OPAQUE(a); /* field access by displacement: see opaque.h (measured) */
    a->hb_armed = 1;
    if (link_begin(SNP_MSG_IDENTIFY_REPLY, SNP_MSG_IDENTIFY_REPLY_MIN_LEN)) {
        link_u8(f->seq);
        link_u8(SNP_PROTOCOL_VERSION);
        link_u8(FW_MAJOR);
        link_u8(FW_MINOR);
        link_u8(FW_PATCH);
        link_u32(SNP_SCHEMA_HASH);
        link_u8(BOARD_TYPE);
        link_u16(SNP_CAPABILITY_SERVO | SNP_CAPABILITY_HX711 | SNP_CAPABILITY_EEPROM_CONFIG |
                 SNP_CAPABILITY_SPREAD |
                 (a->vib.pin >= 0 ? SNP_CAPABILITY_VIBRATOR : 0u));
        link_u8(hal_uart_rx_capacity());
        link_u8(a->reset_flags);
        link_end();
    }
    return CMD_REPLIED;
}

/* ping is the host's heartbeat and its state query: pong is the board's heartbeat (time, gripper
 * state, faults, aperture, target, pulse, streaming; protocol 2 folded heartbeat and state_reply
 * into it). */
static uint8_t cmd_ping(struct app *a, const snp_frame_t *f)
{
    snp_ping_t in;
    uint8_t err = snp_read_ping(f->payload, &in);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (link_begin(SNP_MSG_PONG, SNP_MSG_PONG_MIN_LEN)) {
        link_u8(f->seq);
        link_u16(in.token);
        link_bytes(&a->now_us, 4);
        link_u8(a->grip.state);
        link_u16(a->faults.active);
        link_u16(a->grip.pos);
        link_u16(a->grip.target);
        link_u16(servo_read_us(&a->servo));
        link_u8(a->scale.streaming);
        link_end();
    }
    return CMD_REPLIED;
}

static uint8_t cmd_set_aperture(struct app *a, const snp_frame_t *f)
{
    snp_set_aperture_t m;
    uint8_t err = snp_read_set_aperture(f->payload, &m);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (a->safe) {
        return SNP_ERR_FAULTED;
    }
    return gripper_move(&a->grip, &a->cfg, m.aperture_mm_x100, m.speed_mm_s_x10, a->now_ms);
}

static uint8_t cmd_spread(struct app *a, const snp_frame_t *f)
{
    snp_spread_t m;
    uint8_t err = snp_read_spread(f->payload, &m);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (a->safe) {
        return SNP_ERR_FAULTED;
    }
    return gripper_spread(&a->grip, &a->cfg, m.max_mm_x100, m.open_speed_mm_s_x10, m.dwell_s_x1000,
                          m.close_mm_x100, m.close_speed_mm_s_x10, a->now_ms);
}

static uint8_t cmd_stop(struct app *a, const snp_frame_t *f)
{
    (void)f;
    app_halt(a);
    return SNP_ERR_OK;
}

_Static_assert(SCALE_BATCH_MAX == 16u, "scale_start.batch_samples is 1..16 in the spec");

static uint8_t cmd_scale_start(struct app *a, const snp_frame_t *f)
{
    snp_scale_start_t m;
    uint8_t err = snp_read_scale_start(f->payload, &m);
    if (err != SNP_ERR_OK) {
        return err;
    }
    /* the unpack checked rate (10/80), gain (1..3) and batch (1..16) against the spec */
    hx711_power(&a->hx, 1, a->now_ms);
    hx711_configure(&a->hx, m.rate, m.gain, a->now_ms); /* the rate the RATE pin is wired for */
    scale_start(&a->scale, m.batch_samples);
    return SNP_ERR_OK;
}

static uint8_t cmd_scale_stop(struct app *a, const snp_frame_t *f)
{
    (void)f;
    scale_stop(&a->scale);
    return SNP_ERR_OK;
}

static uint8_t cmd_scale_power(struct app *a, const snp_frame_t *f)
{
    snp_scale_power_t m;
    uint8_t err = snp_read_scale_power(f->payload, &m);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (!m.on && scale_abort(&a->scale, SNP_ERR_BAD_STATE)) {
        a->tare_due = 1;
    }
    hx711_power(&a->hx, m.on, a->now_ms);
    return SNP_ERR_OK;
}

/* Averaging needs a running, healthy HX711, and the previous result out. */
static uint8_t cmd_tare(struct app *a, const snp_frame_t *f)
{
    snp_tare_t m;
    uint8_t err = snp_read_tare(f->payload, &m);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (a->hx.state == HX711_OFF) {
        return SNP_ERR_BAD_STATE;
    }
    uint16_t bad = SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_UNPLUGGED) | SNP_FAULT_BIT(SNP_FAULT_CODE_HX711_DESYNC);
    if (a->faults.present & bad) {
        return SNP_ERR_FAULTED;
    }
    return a->tare_due ? SNP_ERR_BUSY /* the previous result is not out yet */ : scale_tare(&a->scale, m.n_samples);
}

static uint8_t cmd_vibrate(struct app *a, const snp_frame_t *f)
{
    snp_vibrate_t m;
    uint8_t err = snp_read_vibrate(f->payload, &m);
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (a->safe) {
        return SNP_ERR_FAULTED;
    }
    return vibrator_start(&a->vib, m.duty_pct, m.duration_s_x1000, a->now_ms);
}

static void send_config_value(struct app *a, uint8_t re_seq, uint8_t key)
{
    if (link_begin(SNP_MSG_CONFIG_VALUE, SNP_MSG_CONFIG_VALUE_MIN_LEN)) {
        link_u8(re_seq);
        link_u8(key);
        link_bytes(&a->cfg.v[key], 4); /* int32, little-endian in RAM as on the wire */
        link_end();
    }
}

static uint8_t cmd_config_get(struct app *a, const snp_frame_t *f)
{
    snp_config_get_t m;
    uint8_t err = snp_read_config_get(f->payload, &m); /* the key is checked against the spec's enum */
    if (err != SNP_ERR_OK) {
        return err;
    }
    send_config_value(a, f->seq, m.key);
    return CMD_REPLIED;
}

/* Keys that change the motion mapping cannot change under a running move. */
static uint8_t motion_key(uint8_t key)
{
    return key <= SNP_CONFIG_KEY_SOFT_MAX_MM;
}

static uint8_t cmd_config_set(struct app *a, const snp_frame_t *f)
{
    snp_config_set_t m;
    uint8_t err = snp_read_config_set(f->payload, &m); /* key and value checked against the spec */
    if (err != SNP_ERR_OK) {
        return err;
    }
    if (motion_key(m.key) && gripper_busy(&a->grip)) {
        return SNP_ERR_BUSY;
    }
    int32_t old = a->cfg.v[m.key];
    a->cfg.v[m.key] = m.value; /* config_set's range check is the read's */
    if (config_pins_ok(OPAQUE(&a->cfg)) != SNP_ERR_OK) {
        a->cfg.v[m.key] = old; /* a pin the board cannot use: refused, nothing changed */
        return SNP_ERR_OUT_OF_RANGE;
    }
    app_apply_config(a, m.key);
    send_config_value(a, f->seq, m.key);
    return CMD_REPLIED;
}

static uint8_t cmd_config_save(struct app *a, const snp_frame_t *f)
{
    (void)f;
    if (config_consistent(&a->cfg) != SNP_ERR_OK) {
        return SNP_ERR_OUT_OF_RANGE; /* never persist a table that cannot drive the gripper */
    }
    config_save_start(&a->writer, &a->cfg);
    return SNP_ERR_OK;
}

static uint8_t cmd_config_reset(struct app *a, const snp_frame_t *f)
{
    a = OPAQUE(a); /* field access by displacement: see opaque.h (measured) */
    (void)f;
    if (gripper_busy(&a->grip)) {
        return SNP_ERR_BUSY;
    }
    config_defaults(&a->cfg);
    app_apply_all_config(a);
    return SNP_ERR_OK;
}

static uint8_t cmd_clear_fault(struct app *a, const snp_frame_t *f)
{
    snp_clear_fault_t m;
    uint8_t err = snp_read_clear_fault(f->payload, &m);
    return err == SNP_ERR_OK ? fault_clear(&a->faults, m.mask) : err;
}

/* The payload length of each command at index msg_id - 1 (host-to-board ids run 1..15 without
 * a gap; host-to-board payloads are fixed-size; the lengths come from the generated header, so
 * they cannot drift from the spec). run() tests the length, so the handlers use snp_read_*: the
 * generated unpack without the length test. */
#define LEN(name) [SNP_MSG_##name - 1u] = SNP_MSG_##name##_MIN_LEN
static const uint8_t cmd_len[] ROM = {
    LEN(IDENTIFY), LEN(PING), LEN(SET_APERTURE), LEN(SPREAD), LEN(STOP),
    LEN(SCALE_START), LEN(SCALE_STOP), LEN(SCALE_POWER), LEN(TARE), LEN(VIBRATE),
    LEN(CONFIG_GET), LEN(CONFIG_SET), LEN(CONFIG_SAVE), LEN(CONFIG_RESET), LEN(CLEAR_FAULT),
};
#undef LEN
#define CMD_COUNT (sizeof cmd_len / sizeof cmd_len[0])
_Static_assert(CMD_COUNT == 15u && SNP_MSG_IDENTIFY == 1u && SNP_MSG_SCALE_POWER == CMD_COUNT,
               "host-to-board ids are 1..15, one handler each");

/* Dispatch by a switch, not a table of handler pointers: LTO inlines each handler (one call
 * site each), so 15 prologues/epilogues and the pointer table go (measured -18 B). */
static uint8_t run(struct app *a, const snp_frame_t *f)
{
    if (f->msg_id >= SNP_MSG_ACK) {
        return SNP_ERR_BAD_DIRECTION;
    }
    uint8_t i = (uint8_t)(f->msg_id - 1u);
    if (i >= CMD_COUNT) {
        return SNP_ERR_UNKNOWN_MSG;
    }
    if (f->len != rom_read_byte(&cmd_len[i])) {
        return SNP_ERR_BAD_LENGTH;
    }
    switch (f->msg_id) {
#define CMD(name, fn) \
    case SNP_MSG_##name: \
        return fn(a, f)
    CMD(IDENTIFY, cmd_identify);
    CMD(PING, cmd_ping);
    CMD(SET_APERTURE, cmd_set_aperture);
    CMD(SPREAD, cmd_spread);
    CMD(STOP, cmd_stop);
    CMD(SCALE_START, cmd_scale_start);
    CMD(SCALE_STOP, cmd_scale_stop);
    CMD(SCALE_POWER, cmd_scale_power);
    CMD(TARE, cmd_tare);
    CMD(VIBRATE, cmd_vibrate);
    CMD(CONFIG_GET, cmd_config_get);
    CMD(CONFIG_SET, cmd_config_set);
    CMD(CONFIG_SAVE, cmd_config_save);
    CMD(CONFIG_RESET, cmd_config_reset);
    CMD(CLEAR_FAULT, cmd_clear_fault);
#undef CMD
    default:
        return SNP_ERR_UNKNOWN_MSG; /* not reached: every id below CMD_COUNT has a case */
    }
}

static void answer(struct app *a, const snp_frame_t *f, uint8_t verdict)
{
    if (verdict == SNP_ERR_OK) {
        link_send_ack(f->seq, 0);
    } else if (verdict != CMD_REPLIED) {
        link_send_nak(&a->link, f->seq, verdict);
    }
}

void app_handle_frame(struct app *a, const snp_frame_t *f)
{
    struct link *l = &a->link;
    snp_seq_verdict_t v = snp_rx_seq_check(&l->rx, f->seq, snp_msg_resync(f->msg_id));
    if (v == SNP_SEQ_UNSYNCED) {
        link_send_nak(l, f->seq, SNP_ERR_NOT_SYNCED); /* after boot: identify first, nothing runs */
        return;
    }
    a->host_seen_ms = a->now_ms;
    fault_resolve(&a->faults, SNP_FAULT_CODE_HEARTBEAT_LOSS);
    switch (v) {
    case SNP_SEQ_NEW: {
        uint8_t verdict = run(a, f);
        link_remember(l, f->seq, verdict == CMD_REPLIED ? SNP_ERR_OK : verdict);
        answer(a, f, verdict);
        break;
    }
    case SNP_SEQ_DUPLICATE: {
        if (snp_msg_idempotent(f->msg_id)) {
            answer(a, f, run(a, f)); /* queries are answered again */
            break;
        }
        uint8_t prev = link_recall(l, f->seq);
        if (prev == SNP_ERR_OK && f->msg_id == SNP_MSG_CONFIG_SET && f->len >= 1u && f->payload[0] < SNP_CONFIG_KEY_COUNT) {
            send_config_value(a, f->seq, f->payload[0]); /* same reply as the first time */
        } else if (prev == SNP_ERR_OK || prev == 0xFFu) {
            link_send_ack(f->seq, 1);
        } else {
            link_send_nak(l, f->seq, prev);
        }
        break;
    }
    case SNP_SEQ_GAP_NAK:
        link_send_nak(l, f->seq, SNP_ERR_SEQ_GAP);
        break;
    default:
        break;
    }
}
