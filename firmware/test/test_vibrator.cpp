// Vibrator duty: the division-free scaling of percent to the timer's 0..255.
#include <gtest/gtest.h>

#include "fake_hal.h"
#include "snp_messages.h"
#include "vibrator.h"

TEST(Vibrator, DutyIsPercentOf255RoundedForEveryPercent)
{
    fake_reset();
    struct vibrator v;
    vibrator_init(&v, 5);
    for (unsigned pct = 1; pct <= 100; pct++) {
        ASSERT_EQ(vibrator_start(&v, (uint8_t)pct, 1000, 0), SNP_ERR_OK);
        EXPECT_EQ(v.duty, (pct * 255u + 50u) / 100u) << pct << " %";
        EXPECT_EQ(board.vib_duty, v.duty) << pct << " %";
        EXPECT_NE(v.duty, 0) << pct << " %";  // duty != 0 is "on"
    }
    EXPECT_EQ(vibrator_start(&v, 101, 1000, 0), SNP_ERR_OUT_OF_RANGE);
}
