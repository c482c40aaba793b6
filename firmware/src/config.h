/* Persistent configuration: one int32 per protocol config key (wire units), an EEPROM image
 * with a layout version and CRC-16, and a non-blocking byte-at-a-time EEPROM writer. */
#ifndef SNP_CONFIG_H
#define SNP_CONFIG_H

#include <stdint.h>

#include "snp_messages.h"

#ifdef __cplusplus
extern "C" {
#endif

/* EEPROM image: magic "SN" | layout version | key count | int32 LE per key | crc16 LE. */
#define CONFIG_MAGIC0 0x53u
#define CONFIG_MAGIC1 0x4Eu
#define CONFIG_LAYOUT_VERSION 2u /* 2: protocol 2's 17 keys */
#define CONFIG_HEADER_BYTES 4u
#define CONFIG_DATA_BYTES (CONFIG_HEADER_BYTES + 4u * SNP_CONFIG_KEY_COUNT) /* = sizeof(struct config) */
#define CONFIG_IMAGE_BYTES (CONFIG_DATA_BYTES + 2u)
#define CONFIG_EEPROM_ADDR 0u

/* Outcome of config_load; also the CONFIG_CORRUPT fault detail. */
#define CONFIG_LOAD_OK 0u
#define CONFIG_LOAD_BAD_CRC 1u
#define CONFIG_LOAD_OLD_LAYOUT 2u
#define CONFIG_LOAD_BLANK 3u
#define CONFIG_LOAD_INCONSISTENT 4u

/* The header is kept in RAM too, so the image's data bytes are this struct's bytes: the loader
 * reads them in one loop and the writer compares them by index. */
struct config {
    uint8_t hdr[CONFIG_HEADER_BYTES];
    int32_t v[SNP_CONFIG_KEY_COUNT];
};

struct config_writer {
    uint8_t active;
    uint8_t next;      /* next image byte to compare/write */
    uint8_t dirty;     /* this pass wrote something */
    uint8_t crc_phase; /* data is in; writing the CRC */
    uint16_t crc;
};

/* A key whose spec range lies in 0..65535 (calibration, limits, speeds, timeouts in ms). Every
 * value in struct config passed its range check (config_set, defaults; a loaded image is one
 * this firmware wrote from them, its CRC and layout version checked), so the
 * low 16 bits are the value; reading only them keeps the motion maths in 16-bit AVR code. */
static inline uint16_t config_u16(const struct config *c, uint8_t key) { return (uint16_t)c->v[key]; }

void config_defaults(struct config *c);
/* Reads EEPROM; on anything but CONFIG_LOAD_OK, c holds the defaults. */
uint8_t config_load(struct config *c);
/* Range check per key (from the spec), then store. Cross-key checks: config_consistent. */
uint8_t config_set(struct config *c, uint8_t key, int32_t value);
/* SNP_ERR_OK when the calibration table, soft and pulse limits and pins make sense together. */
uint8_t config_consistent(const struct config *c);
/* The vibrator pin is a PWM pin of this board (or -1). */
uint8_t config_pins_ok(const struct config *c);

/* Byte i of the EEPROM image (header, values, then crc). */
uint8_t config_image_byte(const struct config *c, uint16_t crc, uint8_t i);

void config_save_start(struct config_writer *w, const struct config *c);
/* Call every loop; returns 1 exactly once, when the image is completely in EEPROM. */
uint8_t config_save_poll(struct config_writer *w, const struct config *c);

#ifdef __cplusplus
}
#endif

#endif /* SNP_CONFIG_H */
