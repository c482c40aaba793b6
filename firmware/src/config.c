/* EEPROM config layout, CRC and the non-blocking writer (a blocking eeprom_write_block of the
 * 82-byte image would stall the main loop for up to 280 ms). */
#include "config.h"

#include "board.h"
#include "calib.h"
#include "hal.h"
#include "opaque.h"
#include "snp_proto.h"

/* The image stores each int32 little-endian, which is the byte order of both the AVR and the
 * host test build: the RAM copy is written and read as bytes. */
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "config.c assumes a little-endian target"
#endif

_Static_assert(sizeof(struct config) == CONFIG_DATA_BYTES, "struct config is the image's data bytes");

void config_defaults(struct config *c)
{
    c->hdr[0] = CONFIG_MAGIC0;
    c->hdr[1] = CONFIG_MAGIC1;
    c->hdr[2] = CONFIG_LAYOUT_VERSION;
    c->hdr[3] = SNP_CONFIG_KEY_COUNT;
    for (uint8_t k = 0; k < SNP_CONFIG_KEY_COUNT; k++) {
        c->v[k] = snp_config_default(k);
    }
#if BOARD_VIB_OC0B_ARDUINO_PIN != 5
    /* The spec's default vibrator pin is the Uno's OC0B (D5). Elsewhere (Mega: D4) D5 is no
     * PWM pin: with it the defaults were inconsistent, and every move was refused BAD_STATE. */
    c->v[SNP_CONFIG_KEY_VIBRATOR_PIN] = BOARD_VIB_OC0B_ARDUINO_PIN;
#endif
}

uint8_t config_image_byte(const struct config *c, uint16_t crc, uint8_t i)
{
    if (i < CONFIG_DATA_BYTES) {
        return ((const uint8_t *)c)[i];
    }
    return (i == CONFIG_DATA_BYTES) ? (uint8_t)crc : (uint8_t)(crc >> 8);
}

/* CRC of the image's data bytes as EEPROM holds them now (boot check, and the writer's last step). */
static uint16_t eeprom_data_crc(void)
{
    uint16_t crc = 0xFFFFu;
    for (uint8_t i = 0; i < CONFIG_DATA_BYTES; i++) {
        crc = snp_crc16_update(crc, hal_eeprom_read((uint16_t)(CONFIG_EEPROM_ADDR + i)));
    }
    return crc;
}

uint8_t config_load(struct config *c)
{
    c = OPAQUE(c); /* field access by displacement: see opaque.h (measured) */
    for (uint8_t i = 0; i < CONFIG_DATA_BYTES; i++) {
        ((uint8_t *)c)[i] = hal_eeprom_read((uint16_t)(CONFIG_EEPROM_ADDR + i));
    }
    const uint8_t *hdr = c->hdr;
    uint8_t status = CONFIG_LOAD_OK;
    if (hdr[0] == 0xFFu && hdr[1] == 0xFFu) {
        status = CONFIG_LOAD_BLANK;
    } else if (hdr[0] != CONFIG_MAGIC0 || hdr[1] != CONFIG_MAGIC1) {
        status = CONFIG_LOAD_BAD_CRC;
    } else if (hdr[2] != CONFIG_LAYOUT_VERSION || hdr[3] != SNP_CONFIG_KEY_COUNT) {
        status = CONFIG_LOAD_OLD_LAYOUT;
    }
    if (status == CONFIG_LOAD_OK) {
        uint16_t crc = eeprom_data_crc();
        uint16_t got = (uint16_t)(hal_eeprom_read(CONFIG_EEPROM_ADDR + CONFIG_IMAGE_BYTES - 2u) |
                                  ((uint16_t)hal_eeprom_read(CONFIG_EEPROM_ADDR + CONFIG_IMAGE_BYTES - 1u) << 8));
        if (got != crc) {
            status = CONFIG_LOAD_BAD_CRC;
        }
    }
    /* A CRC-valid image of this layout is one this firmware wrote, from range-checked values
     * (config_set, defaults): no per-key range check again (session 6, -72 B of flash). The
     * cross-key check stays: it also guards a table written before a later one was set. */
    if (status == CONFIG_LOAD_OK && config_consistent(c) != SNP_ERR_OK) {
        status = CONFIG_LOAD_INCONSISTENT;
    }
    if (status != CONFIG_LOAD_OK) {
        config_defaults(c);
    }
    return status;
}

uint8_t config_set(struct config *c, uint8_t key, int32_t value)
{
    uint8_t err = snp_config_check(key, value);
    if (err == SNP_ERR_OK) {
        c->v[key] = value;
    }
    return err;
}

/* The pin key ranges over -1..19 (checked on every store): its low byte is the value. A PWM pin
 * of this board is none of the pins the firmware drives otherwise (UART, HX711, servo, LED). */
uint8_t config_pins_ok(const struct config *c)
{
    int8_t vib = (int8_t)c->v[SNP_CONFIG_KEY_VIBRATOR_PIN];
    return (vib >= 0 && !hal_vib_pin_ok(vib)) ? SNP_ERR_OUT_OF_RANGE : SNP_ERR_OK;
}

uint8_t config_consistent(const struct config *c)
{
    return calib_check(c) != SNP_ERR_OK ? SNP_ERR_OUT_OF_RANGE : config_pins_ok(c);
}

/* noinline (measured, session 4): -4 B */
__attribute__((noinline)) void config_save_start(struct config_writer *w, const struct config *c)
{
    (void)c;
    w->active = 1;
    w->next = 0;
    w->dirty = 0;
    w->crc_phase = 0;
}

/* Data bytes first, pass after pass until a pass finds nothing to write (so a config change
 * made while writing is picked up), then the CRC of what EEPROM now holds. A power cut before
 * the CRC lands leaves a CRC mismatch, which the next boot reports. */
uint8_t config_save_poll(struct config_writer *w, const struct config *c)
{
    w = OPAQUE(w); /* field access by displacement: see opaque.h */
    if (!w->active || !hal_eeprom_ready()) {
        return 0;
    }
    for (;;) {
        if (w->next == CONFIG_DATA_BYTES && !w->crc_phase) {
            if (w->dirty) { /* a pass that wrote: another one, until one finds nothing to write */
                w->dirty = 0;
                w->next = 0;
                return 0;
            }
            w->crc = eeprom_data_crc();
            w->crc_phase = 1;
        }
        if (w->next == CONFIG_IMAGE_BYTES) {
            break;
        }
        uint8_t want = config_image_byte(c, w->crc, w->next);
        uint16_t addr = (uint16_t)(CONFIG_EEPROM_ADDR + w->next);
        w->next++;
        if (hal_eeprom_read(addr) != want) {
            hal_eeprom_write(addr, want); /* at most one 3.4 ms write started per call */
            w->dirty = 1;
            return 0;
        }
    }
    w->active = 0;
    return 1;
}
