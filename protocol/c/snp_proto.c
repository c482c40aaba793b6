/* Framing: CRC-16/CCITT-FALSE, COBS encode, incremental COBS+CRC decode, receive sequence. */
#include "snp_proto.h"

uint16_t snp_crc16_update(uint16_t crc, uint8_t byte)
{
    /* Byte-at-a-time form of the 0x1021 shift register, derived from x^16 + x^12 + x^5 + 1:
     * the top byte's feedback terms are folded in with shifts, no loop and no table. */
    crc = (uint16_t)((crc >> 8) | (crc << 8));
    crc ^= byte;
    crc ^= (uint16_t)((crc & 0xFFu) >> 4);
    crc ^= (uint16_t)(crc << 12);
    crc ^= (uint16_t)((crc & 0xFFu) << 5);
    return crc;
}

uint16_t snp_crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc = snp_crc16_update(crc, data[i]);
    }
    return crc;
}

/* COBS-encode one raw byte; code_at is where the current block's code byte lives. */
static void cobs_put(uint8_t *out, uint8_t *n, uint8_t *code_at, uint8_t byte)
{
    if (byte == 0u) {
        out[*code_at] = (uint8_t)(*n - *code_at);
        *code_at = (*n)++;
    } else {
        out[(*n)++] = byte;
        /* raw frames are <= 62 bytes, so a block never reaches the 254-byte COBS limit */
    }
}

uint8_t snp_frame_encode(uint8_t *out, uint8_t cap, uint8_t seq, uint8_t msg_id,
                         const uint8_t *payload, uint8_t len)
{
    if (len > SNP_MAX_PAYLOAD || cap < (uint8_t)(len + SNP_HEADER_BYTES + SNP_CRC_BYTES + 2u)) {
        return 0;
    }
    uint8_t n = 1, code_at = 0;
    uint16_t crc = 0xFFFFu;
    crc = snp_crc16_update(crc, seq);
    cobs_put(out, &n, &code_at, seq);
    crc = snp_crc16_update(crc, msg_id);
    cobs_put(out, &n, &code_at, msg_id);
    for (uint8_t i = 0; i < len; i++) {
        crc = snp_crc16_update(crc, payload[i]);
        cobs_put(out, &n, &code_at, payload[i]);
    }
    cobs_put(out, &n, &code_at, (uint8_t)crc);
    cobs_put(out, &n, &code_at, (uint8_t)(crc >> 8));
    out[code_at] = (uint8_t)(n - code_at);
    out[n++] = 0u;
    return n;
}

void snp_decoder_init(snp_decoder_t *d)
{
    d->wire_len = 0;
    d->flags = 0;
}

static snp_dec_status_t dec_error(snp_decoder_t *d, uint8_t code, snp_frame_t *out)
{
    if (d->flags & SNP_DECF_EPISODE) {
        return SNP_DEC_NONE;
    }
    d->flags |= SNP_DECF_EPISODE;
    out->error = code;
    out->len = 0;
    out->payload = d->buf;
    return SNP_DEC_ERROR;
}

/* A delimiter arrived: judge the chunk in a fixed order (length, COBS, size, CRC). */
static snp_dec_status_t dec_end(snp_decoder_t *d, snp_frame_t *out)
{
    uint8_t n = d->wire_len;
    d->wire_len = 0;
    if (n == 0u) {
        return SNP_DEC_NONE; /* idle delimiter */
    }
    if (n > SNP_MAX_COBS) {
        return dec_error(d, SNP_ERR_TOO_LONG, out);
    }
    /* COBS in place: each block is a code byte, code - 1 data bytes, and an implied zero unless
     * the code is 0xFF or the block is the last one */
    uint8_t *b = d->buf;
    uint8_t i = 0, len = 0;
    while (i < n) {
        uint8_t code = b[i++];
        if ((uint8_t)(code - 1u) > (uint8_t)(n - i)) {
            return dec_error(d, SNP_ERR_BAD_COBS, out); /* the block runs past the delimiter */
        }
        for (uint8_t k = 1; k < code; k++) {
            b[len++] = b[i++];
        }
        if (code != 0xFFu && i < n) {
            b[len++] = 0u;
        }
    }
    if (len < SNP_HEADER_BYTES + SNP_CRC_BYTES) {
        return dec_error(d, SNP_ERR_SHORT_FRAME, out);
    }
    uint8_t body = (uint8_t)(len - SNP_CRC_BYTES);
    uint16_t got = (uint16_t)(b[body] | ((uint16_t)b[body + 1u] << 8));
    if (snp_crc16(b, body) != got) {
        return dec_error(d, SNP_ERR_BAD_CRC, out);
    }
    d->flags &= (uint8_t)~SNP_DECF_EPISODE;
    out->seq = b[0];
    out->msg_id = b[1];
    out->payload = b + SNP_HEADER_BYTES;
    out->len = (uint8_t)(body - SNP_HEADER_BYTES);
    out->error = SNP_ERR_OK;
    return SNP_DEC_FRAME;
}

snp_dec_status_t snp_decoder_feed(snp_decoder_t *d, uint8_t byte, snp_frame_t *out)
{
    if (byte == 0u) {
        return dec_end(d, out);
    }
    uint8_t n = d->wire_len;
    if (n <= SNP_MAX_COBS) { /* beyond: overlong, discarded until the delimiter */
        if (n < SNP_MAX_COBS) {
            d->buf[n] = byte;
        }
        d->wire_len = (uint8_t)(n + 1u);
    }
    return SNP_DEC_NONE;
}

void snp_rx_seq_init(snp_rx_seq_t *rx)
{
    rx->expected = 0;
    rx->flags = 0;
}

snp_seq_verdict_t snp_rx_seq_check(snp_rx_seq_t *rx, uint8_t seq, uint8_t resync)
{
    if (!resync && !(rx->flags & SNP_RXF_SYNCED)) {
        return SNP_SEQ_UNSYNCED;
    }
    if (resync || seq == rx->expected) {
        rx->expected = (uint8_t)(seq + 1u);
        rx->flags = SNP_RXF_SYNCED;
        return SNP_SEQ_NEW;
    }
    if ((uint8_t)(rx->expected - seq) <= 128u) {
        return SNP_SEQ_DUPLICATE; /* behind expected: a retransmission of something executed */
    }
    if (rx->flags & SNP_RXF_NAKED) {
        return SNP_SEQ_GAP_SILENT;
    }
    rx->flags |= SNP_RXF_NAKED;
    return SNP_SEQ_GAP_NAK;
}

uint8_t snp_rx_seq_on_error(snp_rx_seq_t *rx)
{
    if (rx->flags & SNP_RXF_NAKED) {
        return 0;
    }
    rx->flags |= SNP_RXF_NAKED;
    return 1;
}
