/* Station protocol framing: CRC-16, COBS frame encoder, incremental decoder, receive-sequence
 * tracking. No dynamic allocation, no 64-bit math, no RAM tables: builds for AVR and host.
 *
 * Wire format (see protocol/README.md):
 *   raw  = seq u8 | msg_id u8 | payload (0..58) | crc16 u16 little-endian
 *   wire = COBS(raw) | 0x00          (<= 64 bytes; a leading 0x00 is allowed and ignored)
 *   crc16 = CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over seq, msg_id, payload.
 */
#ifndef SNP_PROTO_H
#define SNP_PROTO_H

#include <stddef.h>
#include <stdint.h>

#include "snp_messages.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SNP_HEADER_BYTES 2u
#define SNP_CRC_BYTES 2u
#define SNP_MAX_RAW (SNP_HEADER_BYTES + SNP_MAX_PAYLOAD + SNP_CRC_BYTES) /* 62 */
#define SNP_MAX_COBS (SNP_MAX_WIRE_BYTES - 1u)                           /* 63, without delimiter */

/* Constant tables (config ranges) live in flash on the AVR, with no RAM copy; plain const
 * elsewhere. */
#ifdef __AVR__
#include <avr/pgmspace.h>
#define SNP_ROM PROGMEM
#define snp_rom_i32(p) ((int32_t)pgm_read_dword(p))
#define snp_rom_u8(p) ((uint8_t)pgm_read_byte(p))
#define snp_rom_i16(p) ((int16_t)pgm_read_word(p))
#else
#define SNP_ROM
#define snp_rom_i32(p) (*(p))
#define snp_rom_u8(p) (*(p))
#define snp_rom_i16(p) (*(p))
#endif

/* Little-endian field access used by the generated pack/unpack code. */
static inline void snp_put_u8(uint8_t *p, uint8_t v) { p[0] = v; }
static inline void snp_put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void snp_put_i16(uint8_t *p, int16_t v) { snp_put_u16(p, (uint16_t)v); }
static inline void snp_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}
static inline void snp_put_i32(uint8_t *p, int32_t v) { snp_put_u32(p, (uint32_t)v); }
static inline void snp_put_i24(uint8_t *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    p[0] = (uint8_t)u; p[1] = (uint8_t)(u >> 8); p[2] = (uint8_t)(u >> 16);
}
static inline uint8_t snp_get_u8(const uint8_t *p) { return p[0]; }
static inline uint16_t snp_get_u16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static inline int16_t snp_get_i16(const uint8_t *p) { return (int16_t)snp_get_u16(p); }
static inline uint32_t snp_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static inline int32_t snp_get_i32(const uint8_t *p) { return (int32_t)snp_get_u32(p); }
static inline int32_t snp_get_i24(const uint8_t *p)
{
    uint32_t u = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16);
    if (u & 0x800000UL) {
        u |= 0xFF000000UL; /* sign-extend bit 23 */
    }
    return (int32_t)u;
}

/* CRC-16/CCITT-FALSE, byte-wise without a table (512 bytes of RAM or flash are dearer here). */
uint16_t snp_crc16_update(uint16_t crc, uint8_t byte);
uint16_t snp_crc16(const uint8_t *data, size_t len); /* also usable for the EEPROM config */

/* Encode one frame (COBS + trailing 0x00) into out. Returns the wire length, or 0 when
 * len > SNP_MAX_PAYLOAD or cap is too small (cap >= len + 6 always suffices). */
uint8_t snp_frame_encode(uint8_t *out, uint8_t cap, uint8_t seq, uint8_t msg_id,
                         const uint8_t *payload, uint8_t len);

typedef enum {
    SNP_DEC_NONE = 0,  /* need more bytes */
    SNP_DEC_FRAME = 1, /* a CRC-valid frame is in the snp_frame_t */
    SNP_DEC_ERROR = 2  /* a damaged frame; first error of a resync episode only */
} snp_dec_status_t;

typedef struct {
    uint8_t seq;
    uint8_t msg_id;
    uint8_t len;
    uint8_t error;          /* SNP_ERR_* when status is SNP_DEC_ERROR */
    const uint8_t *payload; /* points into the decoder: valid until the next feed */
} snp_frame_t;

/* 65 bytes. Resync: every 0x00 ends a frame, so damage costs only the frame it hits. The wire
 * bytes are kept as they come and COBS-decoded in place at the delimiter (the decoded frame is
 * never longer than its encoding, so the write position never passes the read position). */
typedef struct {
    uint8_t buf[SNP_MAX_COBS];
    uint8_t wire_len; /* encoded bytes since the last delimiter (SNP_MAX_COBS + 1: overlong) */
    uint8_t flags;    /* SNP_DECF_* */
} snp_decoder_t;

#define SNP_DECF_EPISODE 0x01u /* an error was reported; later ones are silent until a good frame */

void snp_decoder_init(snp_decoder_t *d);
/* Feed one byte. Errors inside one episode after the first are dropped silently. */
snp_dec_status_t snp_decoder_feed(snp_decoder_t *d, uint8_t byte, snp_frame_t *out);

/* Board-side receive sequence: go-back-N, execute each seq once, at most one NAK per episode. */
typedef enum {
    SNP_SEQ_NEW = 0,       /* execute, then ack/reply with this seq */
    SNP_SEQ_DUPLICATE = 1, /* already executed: re-send ack (duplicate=1) or re-answer a query */
    SNP_SEQ_GAP_NAK = 2,   /* out of order: send nak(SEQ_GAP, expected) */
    SNP_SEQ_GAP_SILENT = 3, /* out of order, NAK already sent this episode: drop */
    SNP_SEQ_UNSYNCED = 4    /* no identify since boot: nak(NOT_SYNCED), not executed */
} snp_seq_verdict_t;

typedef struct {
    uint8_t expected; /* next seq to execute */
    uint8_t flags;    /* SNP_RXF_* */
} snp_rx_seq_t;

#define SNP_RXF_SYNCED 0x01u
#define SNP_RXF_NAKED 0x02u

void snp_rx_seq_init(snp_rx_seq_t *rx);
/* Classify a CRC-valid host frame. resync != 0 (identify) is accepted at any seq and syncs;
 * anything else before the first identify is SNP_SEQ_UNSYNCED. */
snp_seq_verdict_t snp_rx_seq_check(snp_rx_seq_t *rx, uint8_t seq, uint8_t resync);
/* After a decoder error: returns 1 if a NAK(code, expected) should be sent (first in episode). */
uint8_t snp_rx_seq_on_error(snp_rx_seq_t *rx);

#ifdef __cplusplus
}
#endif

#endif /* SNP_PROTO_H */
