/* Load-cell scale: batches raw HX711 counts for streaming (index + board time of the first
 * sample; a sample that finds the buffer full is counted but dropped, so the host sees a gap),
 * and the averaging behind tare, which completes only when its samples are in. (Calibration,
 * counts/g, is the host's since protocol 2: it averages the stream and stores the result.) */
#ifndef SNP_SCALE_H
#define SNP_SCALE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SCALE_BATCH_MAX 16u
/* A sample further than this from the first one of an average means the load moved (it also
 * bounds the sum: 1000 x 2^21 < 2^31). */
#define SCALE_UNSTABLE_COUNTS (1L << 21)

/* Packed: the result fields lie as tare_done has them (events.c). */
struct __attribute__((packed)) scale {
    uint8_t streaming, flush, batch_n, count;
    uint32_t index;       /* samples since scale_start, dropped ones included */

    uint8_t op;          /* a tare is averaging */
    uint8_t op_status;   /* the result, in wire order: status, value, n */
    int32_t res_value;   /* the mean (the new offset), 0 after an error */
    uint16_t res_n;
    uint16_t op_n, op_got;
    int32_t op_x0, op_sum;
    /* sample_batch as the wire has it; last: everything above is within the 63-byte ldd/std
     * displacement of the struct */
    uint32_t first_index; /* of buf[0] */
    uint32_t first_t_us;
    uint8_t buf[3u * SCALE_BATCH_MAX]; /* 24-bit samples, little-endian, as on the wire */
};

void scale_init(struct scale *s);
void scale_start(struct scale *s, uint8_t batch_n);
void scale_stop(struct scale *s); /* the partial batch is still sent */
/* A new sample from the HX711; returns 1 when it completed a tare (see op_status, res_*). */
uint8_t scale_sample(struct scale *s, int32_t counts, uint32_t t_us, uint8_t saturated);
uint8_t scale_batch_ready(const struct scale *s);
int32_t scale_batch_sample(const struct scale *s, uint8_t i);
void scale_batch_sent(struct scale *s);
/* Average the next n samples: SNP_ERR_BUSY while a tare runs. */
uint8_t scale_tare(struct scale *s, uint16_t n);
/* End a running tare with an error (HX711 fault): returns 1 if one was running. */
uint8_t scale_abort(struct scale *s, uint8_t status);

#ifdef __cplusplus
}
#endif

#endif /* SNP_SCALE_H */
