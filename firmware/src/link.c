/* Link layer: the frame writer and the seq verdict history. */
#include "link.h"

#include "hal.h"

/* The frame being written: its bytes sit in the UART ring beyond what the ISR may send. */
static struct {
    uint8_t seq;     /* of the next frame */
    uint8_t n;       /* wire bytes written */
    uint8_t code_at; /* where the open COBS block's code byte goes */
    uint16_t crc;
#ifndef __AVR__
    uint8_t left; /* payload bytes still due (host build: a wrong length fails the tests) */
#endif
} tx;

void link_init(struct link *l)
{
    /* *l is all zeros (app_init): decoder, receive sequence and verdict history (0: empty)
     * are initialised by that */
    (void)l;
    tx.seq = 0;
}

/* One raw byte: into the CRC, then COBS (a zero closes the block; raw frames are <= 62 bytes,
 * so a block never reaches the 254-byte limit). */
static void raw_byte(uint8_t b)
{
    tx.crc = snp_crc16_update(tx.crc, b);
    if (b == 0u) {
        hal_uart_tx_put(tx.code_at, (uint8_t)(tx.n - tx.code_at));
        tx.code_at = tx.n++;
    } else {
        hal_uart_tx_put(tx.n++, b);
    }
}

uint8_t link_begin(uint8_t msg_id, uint8_t len)
{
    /* header, CRC, at most one COBS byte more than the raw frame, and the delimiter */
    if (hal_uart_tx_free() < (uint8_t)(len + SNP_HEADER_BYTES + SNP_CRC_BYTES + 2u)) {
        return 0;
    }
    tx.n = 1;
    tx.code_at = 0;
    tx.crc = 0xFFFFu;
    raw_byte(tx.seq);
    raw_byte(msg_id);
#ifndef __AVR__
    tx.left = len;
#endif
    return 1;
}

void link_u8(uint8_t v)
{
#ifndef __AVR__
    if (tx.left-- == 0u) {
        __builtin_trap(); /* more payload than link_begin announced */
    }
#endif
    raw_byte(v);
}

void link_u16(uint16_t v)
{
    link_u8((uint8_t)v);
    link_u8((uint8_t)(v >> 8));
}

/* noinline (measured): inlined by LTO it cost 10 B more */
__attribute__((noinline)) void link_u32(uint32_t v)
{
    link_u16((uint16_t)v);
    link_u16((uint16_t)(v >> 16));
}

void link_bytes(const void *p, uint8_t n)
{
    for (const uint8_t *b = p; n != 0u; n--) {
        link_u8(*b++);
    }
}

void link_end(void)
{
#ifndef __AVR__
    if (tx.left != 0u) {
        __builtin_trap(); /* less payload than link_begin announced */
    }
#endif
    uint16_t crc = tx.crc;
    raw_byte((uint8_t)crc);
    raw_byte((uint8_t)(crc >> 8));
    hal_uart_tx_put(tx.code_at, (uint8_t)(tx.n - tx.code_at));
    hal_uart_tx_put(tx.n++, 0u);
    hal_uart_tx_commit(tx.n);
    tx.seq++;
}

void link_remember(struct link *l, uint8_t seq, uint8_t err)
{
    l->hist_seq[l->hist_head] = seq;
    l->hist_err[l->hist_head] = (uint8_t)(err + 1u); /* 0 is an empty slot; verdicts are < 0xFE */
    l->hist_head = (uint8_t)((l->hist_head + 1u) % LINK_HISTORY);
}

uint8_t link_recall(const struct link *l, uint8_t seq)
{
    for (uint8_t i = 0; i < LINK_HISTORY; i++) {
        if (l->hist_err[i] != 0u && l->hist_seq[i] == seq) {
            return (uint8_t)(l->hist_err[i] - 1u);
        }
    }
    return 0xFFu;
}

uint8_t link_send_ack(uint8_t re_seq, uint8_t duplicate)
{
    if (!link_begin(SNP_MSG_ACK, SNP_MSG_ACK_MIN_LEN)) {
        return 0;
    }
    link_u8(re_seq);
    link_u8(duplicate);
    link_end();
    return 1;
}

uint8_t link_send_nak(const struct link *l, uint8_t re_seq, uint8_t code)
{
    if (!link_begin(SNP_MSG_NAK, SNP_MSG_NAK_MIN_LEN)) {
        return 0;
    }
    link_u8(re_seq);
    link_u8(code);
    link_u8(l->rx.expected);
    link_end();
    return 1;
}
