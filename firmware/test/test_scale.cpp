// The tare average and the streaming buffer (counts/g is computed on the host since protocol 2).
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
    EXPECT_EQ(s.res_value, 1002);  // 1002.0 mean: the offset the tare leaves (app.c stores it)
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

TEST(Scale, SaturationAbortsTheAverage)
{
    struct scale s;
    scale_init(&s);
    scale_tare(&s, 10);
    scale_sample(&s, 5, 0, 0);
    ASSERT_EQ(scale_sample(&s, 0x7FFFFF, 0, 1), 1);
    EXPECT_EQ(s.op_status, SNP_ERR_SATURATED);
    EXPECT_EQ(s.op, 0u);  // no average running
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
