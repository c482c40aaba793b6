// Tare/calibrate averaging and the streaming buffer.
#include <gtest/gtest.h>

#include "scale.h"
#include "snp_messages.h"

TEST(Scale, TareCompletesOnlyWhenItsSamplesAreIn)
{
    struct scale s;
    scale_init(&s);
    ASSERT_EQ(scale_tare(&s, 4), SNP_ERR_OK);
    EXPECT_EQ(scale_tare(&s, 4), SNP_ERR_BUSY);
    EXPECT_EQ(scale_sample(&s, 1000, 0, 0), 0);
    EXPECT_EQ(scale_sample(&s, 1002, 0, 0), 0);
    EXPECT_EQ(scale_sample(&s, 1001, 0, 0), 0);
    EXPECT_EQ(scale_sample(&s, 1005, 0, 0), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_OK);
    EXPECT_EQ(s.res_op, SCALE_OP_TARE);
    EXPECT_EQ(s.res_value, 1002);  // 1002.0 mean
    EXPECT_EQ(s.op_offset, 1002);  // the offset the tare leaves (app.c stores it)
    EXPECT_EQ(s.res_noise, 5);     // peak to peak
    EXPECT_EQ(s.res_n, 4);
}

TEST(Scale, TareMeanRoundsNegativeCountsCorrectly)
{
    struct scale s;
    scale_init(&s);
    scale_tare(&s, 2);
    scale_sample(&s, -8000000, 0, 0);
    ASSERT_EQ(scale_sample(&s, -8000003, 0, 0), 1);
    EXPECT_EQ(s.res_value, -8000002);  // -8000001.5 rounds away from zero
}

TEST(Scale, CalibrateComputesCountsPerGram)
{
    struct scale s;
    scale_init(&s);
    ASSERT_EQ(scale_calibrate(&s, 50000, 3, 1000), SNP_ERR_OK);  // 500.00 g on a tare of 1000
    scale_sample(&s, 211000, 0, 0);
    scale_sample(&s, 211001, 0, 0);
    ASSERT_EQ(scale_sample(&s, 210999, 0, 0), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_OK);
    EXPECT_EQ(s.res_value, 420000);  // 420.000 counts/g
    EXPECT_EQ(s.op_offset, 1000);
}

TEST(Scale, CalibrateKeepsFractionalCountsPerGram)
{
    struct scale s;
    scale_init(&s);
    scale_calibrate(&s, 300, 1, 0);  // 3.00 g
    ASSERT_EQ(scale_sample(&s, 1000, 0, 0), 1);
    EXPECT_EQ(s.res_value, 333333);  // 333.333 counts/g
    scale_calibrate(&s, 300, 1, 0);
    ASSERT_EQ(scale_sample(&s, -1000, 0, 0), 1);
    EXPECT_EQ(s.res_value, -333333);  // a cell mounted the other way round
}

TEST(Scale, CalibrateRejectsTooSmallDelta)
{
    struct scale s;
    scale_init(&s);
    scale_calibrate(&s, 100, 2, 1000);  // 1 g giving only 300 counts
    scale_sample(&s, 1300, 0, 0);
    ASSERT_EQ(scale_sample(&s, 1300, 0, 0), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_CAL_DELTA_TOO_SMALL);
}

TEST(Scale, CalibrateRejectsDeltaDrownedInNoise)
{
    struct scale s;
    scale_init(&s);
    scale_calibrate(&s, 10000, 2, 0);
    scale_sample(&s, 5000, 0, 0);  // mean 5500, but 1000 counts peak to peak
    ASSERT_EQ(scale_sample(&s, 6000, 0, 0), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_CAL_DELTA_TOO_SMALL);
}

TEST(Scale, SaturationAbortsTheAverage)
{
    struct scale s;
    scale_init(&s);
    scale_tare(&s, 10);
    scale_sample(&s, 5, 0, 0);
    ASSERT_EQ(scale_sample(&s, 0x7FFFFF, 0, 1), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_SATURATED);
    EXPECT_EQ(s.op, SCALE_OP_NONE);
}

TEST(Scale, LoadMovingDuringTareIsRefused)
{
    struct scale s;
    scale_init(&s);
    scale_tare(&s, 3);
    scale_sample(&s, 0, 0, 0);
    ASSERT_EQ(scale_sample(&s, 3000000, 0, 0), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_OUT_OF_RANGE);
}

TEST(Scale, BatchesCarryIndexAndTimeOfFirstSample)
{
    struct scale s;
    scale_init(&s);
    scale_start(&s, 3);
    for (int i = 0; i < 3; i++) {
        EXPECT_FALSE(scale_batch_ready(&s));
        scale_sample(&s, 100 + i, 1000u * (uint32_t)i, 0);
    }
    ASSERT_TRUE(scale_batch_ready(&s));
    EXPECT_EQ(s.first_index, 0u);
    EXPECT_EQ(s.first_t_us, 0u);
    EXPECT_EQ(scale_batch_sample(&s, 2), 102);
    scale_batch_sent(&s);
    scale_sample(&s, 7, 5000, 0);
    EXPECT_EQ(s.first_index, 3u);
    EXPECT_EQ(s.first_t_us, 5000u);
}

TEST(Scale, FullBufferDropsSamplesButCountsThem)
{
    struct scale s;
    scale_init(&s);
    scale_start(&s, 2);
    for (int i = 0; i < (int)SCALE_BATCH_MAX + 5; i++) {  // the link never takes a batch
        scale_sample(&s, i, 0, 0);
    }
    EXPECT_EQ(s.count, SCALE_BATCH_MAX);
    EXPECT_EQ(s.index, (uint32_t)SCALE_BATCH_MAX + 5u);  // dropped samples are counted
    scale_batch_sent(&s);
    scale_sample(&s, 99, 0, 0);
    EXPECT_EQ(s.first_index, (uint32_t)SCALE_BATCH_MAX + 5u);  // the gap shows the loss
}

TEST(Scale, StopFlushesThePartialBatch)
{
    struct scale s;
    scale_init(&s);
    scale_start(&s, 8);
    scale_sample(&s, 1, 0, 0);
    EXPECT_FALSE(scale_batch_ready(&s));
    scale_stop(&s);
    EXPECT_TRUE(scale_batch_ready(&s));
    scale_batch_sent(&s);
    scale_sample(&s, 2, 0, 0);
    EXPECT_FALSE(scale_batch_ready(&s));  // not streaming any more
}

TEST(Scale, AbsurdCountsPerGramIsRefusedNotWrapped)
{
    struct scale s;
    scale_init(&s);
    scale_calibrate(&s, 1, 1, 0);  // 0.01 g giving 8 million counts: 8e11 x 1000 counts/g
    ASSERT_EQ(scale_sample(&s, 8000000, 0, 0), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_OUT_OF_RANGE);
}

// counts/g x1000 = round(delta x 10^5 / mass_cg), half up on the magnitude, sign kept, refused
// above 10^9: checked against exact 64-bit arithmetic over the spec's whole mass range.
TEST(Scale, CountsPerGramIsTheExactlyRoundedQuotient)
{
    uint32_t rng = 12345u;
    auto next = [&rng]() { return rng = rng * 1103515245u + 12345u; };
    int refused = 0, accepted = 0;
    for (int i = 0; i < 20000; i++) {
        uint32_t r = next();
        uint32_t mass_cg = 1u + (i % 3 == 0 ? (r >> 8) % 2000000u : (r >> 8) % 5000u);
        int32_t delta = (int32_t)(500u + (next() >> 9) % 8388000u) * ((next() >> 16) & 1u ? 1 : -1);
        struct scale s;
        scale_init(&s);
        ASSERT_EQ(scale_calibrate(&s, mass_cg, 1, 0), SNP_ERR_OK);
        ASSERT_EQ(scale_sample(&s, delta, 0, 0), 1);
        uint64_t mag = (uint64_t)(delta < 0 ? -(int64_t)delta : delta);
        uint64_t want = (mag * 100000u * 2u + mass_cg) / (2u * (uint64_t)mass_cg);  // half up
        if (want > 1000000000u) {
            EXPECT_EQ(s.op_status, SNP_ERR_OUT_OF_RANGE) << delta << " / " << mass_cg;
            refused++;
        } else {
            ASSERT_EQ(s.op_status, SNP_ERR_OK) << delta << " / " << mass_cg;
            EXPECT_EQ(s.res_value, delta < 0 ? -(int32_t)want : (int32_t)want) << delta << " / " << mass_cg;
            accepted++;
        }
    }
    EXPECT_GT(refused, 100);  // both outcomes exercised
    EXPECT_GT(accepted, 10000);
}
