/* Link layer over the shared protocol codec (protocol/c): frame decoding, the receive
 * sequence (execute once, go-back-N), the verdicts of recent seqs for duplicates, and frame
 * transmission that never waits (a frame is started only if the UART ring has room for it). */
#ifndef SNP_LINK_H
#define SNP_LINK_H

#include <stdint.h>

#include "snp_proto.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LINK_HISTORY 4u /* = SNP_WINDOW_FRAMES: every retransmittable seq is remembered */
/* Room a command's reply needs (largest reply: identify_reply, 15 payload bytes). */
#define LINK_REPLY_ROOM 24u

struct link {
    snp_decoder_t dec;
    snp_rx_seq_t rx;
    uint8_t hist_head;
    uint8_t hist_seq[LINK_HISTORY];
    uint8_t hist_err[LINK_HISTORY]; /* verdict + 1; 0: empty slot (so a zeroed link is initialised) */
};

/* On a zeroed struct link (a zeroed decoder, receive sequence and history are initialised ones). */
void link_init(struct link *l);

/* Frame writer: link_begin(id, payload length), then the payload fields in wire order, then
 * link_end(). Each field is CRC'd and COBS-encoded straight into the UART ring, which hands the
 * frame to the ISR only at link_end: no payload struct, payload buffer or wire buffer (the
 * generated snp_pack_* functions cost ~10 bytes of flash per payload byte at each use).
 * Same bytes as snp_frame_encode over the snp_pack_* payload (the tests decode every frame
 * with the shared codec). link_begin returns 0, and nothing may be written, when the ring
 * lacks room: the caller keeps its event pending. */
uint8_t link_begin(uint8_t msg_id, uint8_t len);
void link_u8(uint8_t v);
void link_u16(uint16_t v);
void link_u32(uint32_t v);
/* n bytes as they lie in memory: for structs laid out as the wire payload (little-endian). */
void link_bytes(const void *p, uint8_t n);
void link_end(void);

void link_remember(struct link *l, uint8_t seq, uint8_t err);
/* Verdict stored for seq: SNP_ERR_OK, a NAK code, or 0xFF when unknown. */
uint8_t link_recall(const struct link *l, uint8_t seq);
uint8_t link_send_ack(uint8_t re_seq, uint8_t duplicate);
uint8_t link_send_nak(const struct link *l, uint8_t re_seq, uint8_t code);

#ifdef __cplusplus
}
#endif

#endif /* SNP_LINK_H */
