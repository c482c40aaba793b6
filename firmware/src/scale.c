/* Scale streaming buffer, tare and calibration arithmetic. */
#include "scale.h"

#include "opaque.h"
#include "snp_proto.h"

#define SCALE_ERR_SATURATED SNP_ERR_SATURATED
#define SCALE_ERR_DELTA SNP_ERR_CAL_DELTA_TOO_SMALL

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

static uint8_t op_begin(struct scale *s, uint8_t op, uint16_t n)
{
    s = OPAQUE(s); /* field access by displacement: see opaque.h (measured) */
    if (s->op != SCALE_OP_NONE) {
        return SNP_ERR_BUSY;
    }
    if (n == 0u) {
        return SNP_ERR_OUT_OF_RANGE;
    }
    s->op = op;
    s->op_n = n;
    s->op_got = 0;
    s->op_sum = 0;
    return SNP_ERR_OK;
}

uint8_t scale_tare(struct scale *s, uint16_t n) { return op_begin(s, SCALE_OP_TARE, n); }

uint8_t scale_calibrate(struct scale *s, uint32_t mass_cg, uint16_t n, int32_t offset)
{
    s = OPAQUE(s); /* field access by displacement: see opaque.h (measured) */
    if (mass_cg == 0u) {
        return SNP_ERR_OUT_OF_RANGE;
    }
    uint8_t err = op_begin(s, SCALE_OP_CALIBRATE, n);
    if (err == SNP_ERR_OK) {
        s->op_mass_cg = mass_cg;
        s->op_offset = offset;
    }
    return err;
}

/* noinline: five callers (-48 B) */
__attribute__((noinline)) static uint8_t op_end(struct scale *s, uint8_t status)
{
    s->res_op = s->op;
    s->res_n = s->op_got;
    if (s->op == SCALE_OP_CALIBRATE) {
        s->res_noise = s->op_got; /* calibrate_done has no noise field: n_samples follows the value */
    }
    s->op_status = status;
    if (status != SNP_ERR_OK) {
        s->res_value = 0; /* the wire's value after an error */
    }
    s->op = SCALE_OP_NONE;
    return 1;
}

/* noinline (measured): inlined by LTO it cost 2 B more */
__attribute__((noinline)) uint8_t scale_abort(struct scale *s, uint8_t status)
{
    return s->op == SCALE_OP_NONE ? 0 : op_end(s, status);
}

/* round(num / den), half away from zero, for |num| < 2^31, den <= 1000: one unsigned division */
static int32_t div_round(int32_t num, uint16_t den)
{
    uint32_t mag = (uint32_t)(num < 0 ? -num : num);
    int32_t q = (int32_t)((mag + den / 2u) / den);
    return num < 0 ? -q : q;
}

/* round(num * 10^5 / den), half up, for num < 2^24, 1 <= den <= 2 * 10^6 (the spec's mass
 * range), in 32-bit steps (no float, no 64-bit division on the AVR): num * 100 < 2^31 and the
 * remainder times 1000 <= 2 * 10^9 both fit, so 10^5 = 100 * 1000 takes two divisions.
 * 0xFFFFFFFF when the result would exceed 10^9 (beyond any valid counts/g: refused). */
static uint32_t mul1e5_div(uint32_t num, uint32_t den)
{
    num *= 100u;
    uint32_t q = num / den;
    if (q > 1000000UL) {
        return 0xFFFFFFFFUL;
    }
    return q * 1000u + ((num % den) * 1000u + den / 2u) / den;
}

static uint8_t op_finish(struct scale *s)
{
    int32_t mean = s->op_x0 + div_round(s->op_sum, s->op_n);
    int32_t pp = s->op_max - s->op_min;
    s->res_noise = pp > 0xFFFF ? 0xFFFFu : (uint16_t)pp;
    if (s->op == SCALE_OP_TARE) {
        s->res_value = s->op_offset = mean;
        return op_end(s, SNP_ERR_OK);
    }
    int32_t delta = mean - s->op_offset;
    uint32_t mag = (uint32_t)(delta < 0 ? -delta : delta);
    if (mag < (uint32_t)SCALE_MIN_CAL_DELTA || mag < (uint32_t)(SCALE_NOISE_FACTOR * pp) || mag >= (1UL << 24)) {
        return op_end(s, SCALE_ERR_DELTA);
    }
    /* counts/g x1000 = delta / (mass_cg / 100) * 1000 = delta * 10^5 / mass_cg */
    uint32_t cpg = mul1e5_div(mag, s->op_mass_cg);
    if (cpg > 1000000000UL) {
        return op_end(s, SNP_ERR_OUT_OF_RANGE);
    }
    s->res_value = delta < 0 ? -(int32_t)cpg : (int32_t)cpg;
    return op_end(s, SNP_ERR_OK);
}

uint8_t scale_sample(struct scale *s, int32_t counts, uint32_t t_us, uint8_t saturated)
{
    stream_sample(s, counts, t_us);
    if (s->op == SCALE_OP_NONE) {
        return 0;
    }
    if (saturated) {
        return op_end(s, SCALE_ERR_SATURATED);
    }
    if (s->op_got == 0u) {
        s->op_x0 = counts;
        s->op_min = s->op_max = counts;
    }
    int32_t d = counts - s->op_x0;
    if (d > SCALE_UNSTABLE_COUNTS || d < -SCALE_UNSTABLE_COUNTS) {
        return op_end(s, SNP_ERR_OUT_OF_RANGE);
    }
    s->op_sum += d; /* |d| < 2^21 and n <= 1000: no overflow */
    if (counts < s->op_min) {
        s->op_min = counts;
    }
    if (counts > s->op_max) {
        s->op_max = counts;
    }
    if (++s->op_got < s->op_n) {
        return 0;
    }
    return op_finish(s);
}
