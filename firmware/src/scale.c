/* Scale streaming buffer and the tare average. */
#include "scale.h"

#include "opaque.h"
#include "snp_proto.h"

void scale_init(struct scale *s)
{
    *s = (struct scale){0};
    s->batch_n = 1;
}

void scale_start(struct scale *s, uint8_t batch_n)
{
    s = OPAQUE(s); /* field access by displacement: see opaque.h */
    s->streaming = 1;
    s->flush = 0;
    s->batch_n = batch_n;
    s->count = 0;
    s->index = 0;
}

void scale_stop(struct scale *s)
{
    s = OPAQUE(s); /* field access by displacement: see opaque.h (measured) */
    s->streaming = 0;
    s->flush = s->count != 0u;
}

uint8_t scale_batch_ready(const struct scale *s)
{
    return s->count != 0u && (s->flush || s->count >= s->batch_n);
}

int32_t scale_batch_sample(const struct scale *s, uint8_t i) { return snp_get_i24(&s->buf[3u * i]); }

void scale_batch_sent(struct scale *s)
{
    s->count = 0;
    s->flush = 0;
}

static void stream_sample(struct scale *s, int32_t counts, uint32_t t_us)
{
    s = OPAQUE(s); /* field access by displacement: see opaque.h (measured) */
    if (!s->streaming) {
        return;
    }
    if (s->count != SCALE_BATCH_MAX) { /* else the link is behind: the index gap shows it */
        if (s->count == 0u) {
            s->first_index = s->index;
            s->first_t_us = t_us;
        }
        snp_put_i24(&s->buf[3u * s->count++], counts);
    }
    s->index++;
}

uint8_t scale_tare(struct scale *s, uint16_t n)
{
    s = OPAQUE(s); /* field access by displacement: see opaque.h (measured) */
    if (s->op) {
        return SNP_ERR_BUSY;
    }
    if (n == 0u) {
        return SNP_ERR_OUT_OF_RANGE;
    }
    s->op = 1;
    s->op_n = n;
    s->op_got = 0;
    s->op_sum = 0;
    return SNP_ERR_OK;
}

/* noinline: four callers */
__attribute__((noinline)) static uint8_t op_end(struct scale *s, uint8_t status)
{
    s->res_n = s->op_got;
    s->op_status = status;
    if (status != SNP_ERR_OK) {
        s->res_value = 0; /* the wire's value after an error */
    }
    s->op = 0;
    return 1;
}

/* noinline (measured): inlined by LTO it cost 2 B more */
__attribute__((noinline)) uint8_t scale_abort(struct scale *s, uint8_t status)
{
    return s->op ? op_end(s, status) : 0;
}

/* round(num / den), half away from zero, for |num| < 2^31, den <= 1000: one unsigned division */
static int32_t div_round(int32_t num, uint16_t den)
{
    uint32_t mag = (uint32_t)(num < 0 ? -num : num);
    int32_t q = (int32_t)((mag + den / 2u) / den);
    return num < 0 ? -q : q;
}

uint8_t scale_sample(struct scale *s, int32_t counts, uint32_t t_us, uint8_t saturated)
{
    stream_sample(s, counts, t_us);
    if (!s->op) {
        return 0;
    }
    if (saturated) {
        return op_end(s, SNP_ERR_SATURATED);
    }
    if (s->op_got == 0u) {
        s->op_x0 = counts;
    }
    int32_t d = counts - s->op_x0;
    if (d > SCALE_UNSTABLE_COUNTS || d < -SCALE_UNSTABLE_COUNTS) {
        return op_end(s, SNP_ERR_OUT_OF_RANGE);
    }
    s->op_sum += d; /* |d| <= 2^21 and n <= 1000: no overflow */
    if (++s->op_got < s->op_n) {
        return 0;
    }
    s->res_value = s->op_x0 + div_round(s->op_sum, s->op_n);
    return op_end(s, SNP_ERR_OK);
}
