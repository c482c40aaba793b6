// HX711 driver against the datasheet model in fake_hal.cpp.
#include <gtest/gtest.h>

#include "fake_hal.h"
#include "hx711.h"

class Hx711 : public ::testing::Test {
  protected:
    struct hx711 h{};  // all zeros, as app_init leaves it for hx711_init
    uint8_t seen = 0;
    int samples = 0;
    int desyncs = 0, stale = 0;  // events returned by hx711_poll
    // the firmware's 16-bit millisecond clock at the fake board time
    static uint16_t now_ms() { return (uint16_t)(board.now_us / 1000u); }
    void SetUp() override
    {
        fake_reset();
        board.hx.next_ready_us = 4 * board.hx.period_us;  // settling after power-up
        hx711_init(&h, 80, 1, now_ms());
    }
    void run_ms(uint32_t ms)
    {
        for (uint32_t i = 0; i < ms * 5; i++) {
            fake_advance(200);
            uint8_t ev = hx711_poll(&h, now_ms(), (uint16_t)board.now_us);
            seen |= ev;
            samples += (ev & HX711_EV_SAMPLE) != 0;
            desyncs += (ev & HX711_EV_DESYNC) != 0;
            stale += (ev & HX711_EV_STALE) != 0;
        }
    }
};

TEST_F(Hx711, ReadsSignedCountsAtTheConfiguredRate)
{
    board.hx.value = -123456 & 0xFFFFFF;
    run_ms(1050);
    EXPECT_EQ(h.value, -123456);
    EXPECT_NEAR(samples, 81, 1);  // 50 ms settling, then one every 12.5 ms up to 1050 ms
    EXPECT_EQ(seen & (HX711_EV_DESYNC | HX711_EV_NOT_READY | HX711_EV_UNPLUGGED | HX711_EV_STALE | HX711_EV_RATE), 0);
    EXPECT_EQ(board.hx.gain_pulses, 1);  // 25 pulses: channel A, gain 128
    EXPECT_FALSE(board.hx.sck);
}

TEST_F(Hx711, GainPulsesSelectTheNextConversionAndOneSampleIsDropped)
{
    run_ms(100);
    int before = samples;
    uint32_t conv = board.hx.conversions;
    hx711_configure(&h, 80, 3, now_ms());  // A/64: 27 pulses
    run_ms(100);
    EXPECT_EQ(board.hx.gain_pulses, 3);
    EXPECT_EQ(samples - before, (int)(board.hx.conversions - conv) - 1);
}

TEST_F(Hx711, PositiveFullScaleIsSaturation)
{
    board.hx.value = 0x7FFFFF;
    run_ms(100);
    EXPECT_TRUE(seen & HX711_EV_SATURATED);
}

TEST_F(Hx711, UnpluggedIsDetectedWithinTheTimeout)
{
    run_ms(200);
    board.hx.plugged = false;  // DOUT floats high on the pull-up
    seen = 0;
    run_ms(100);
    EXPECT_TRUE(seen & HX711_EV_NOT_READY);  // after 2 periods
    EXPECT_FALSE(seen & HX711_EV_UNPLUGGED);
    run_ms(60);
    EXPECT_TRUE(seen & HX711_EV_UNPLUGGED);  // 150 ms configured
    board.hx.plugged = true;
    seen = 0;
    run_ms(50);
    EXPECT_TRUE(seen & HX711_EV_SAMPLE);
    EXPECT_EQ(h.unplugged, 0);
}

TEST_F(Hx711, AtTenSamplesPerSecondUnpluggedTakesFourPeriods)
{
    hx711_configure(&h, 10, 1, now_ms());
    run_ms(1000);
    board.hx.plugged = false;
    seen = 0;
    run_ms(300);  // 150 ms would be 1.5 periods here: one late conversion, not a missing chip
    EXPECT_FALSE(seen & HX711_EV_UNPLUGGED);
    run_ms(200);
    EXPECT_TRUE(seen & HX711_EV_UNPLUGGED);
}

TEST_F(Hx711, OneDesyncResetsTheChipAndRecovers)
{
    run_ms(100);
    board.hx.stuck_low = true;  // DOUT still low after the gain pulses, once
    seen = 0;
    fake_advance(200);
    seen |= hx711_poll(&h, now_ms(), (uint16_t)board.now_us);
    board.hx.stuck_low = false;
    EXPECT_TRUE(seen & HX711_EV_DESYNC);
    EXPECT_FALSE(seen & HX711_EV_DESYNC_FATAL);
    EXPECT_TRUE(board.hx.sck);  // held high > 60 us to reset the chip
    run_ms(1);
    EXPECT_FALSE(board.hx.sck);
    EXPECT_TRUE(board.hx.powered_down == false);
    seen = 0;
    run_ms(100);
    EXPECT_TRUE(seen & HX711_EV_SAMPLE);
    EXPECT_FALSE(seen & HX711_EV_DESYNC);
    EXPECT_EQ(h.desync_run, 0);
}

TEST_F(Hx711, PersistentDesyncIsFatalAndRetriedOncePerPeriod)
{
    run_ms(100);
    board.hx.stuck_low = true;
    seen = 0;
    run_ms(100);
    EXPECT_TRUE(seen & HX711_EV_DESYNC_FATAL);
    EXPECT_LE(desyncs, 3 + 100 / 12 + 1);  // no back-to-back hammering once fatal
    board.hx.stuck_low = false;
    seen = 0;
    run_ms(200);
    EXPECT_TRUE(seen & HX711_EV_SAMPLE);
    EXPECT_EQ(h.desync_run, 0);
}

TEST_F(Hx711, MissedConversionIsStale)
{
    run_ms(100);
    fake_advance(30000);  // main loop held off for 30 ms (2.4 periods)
    seen = 0;
    run_ms(20);
    EXPECT_TRUE(seen & HX711_EV_STALE);
    EXPECT_GT(h.detail, 25000);
    EXPECT_EQ(stale, 1);
}

TEST_F(Hx711, WrongRatePinIsCaughtByTheRateCheck)
{
    hx711_configure(&h, 10, 1, now_ms());  // config says 10 SPS, chip runs at 80
    run_ms(1500);
    EXPECT_TRUE(seen & HX711_EV_RATE);
    EXPECT_NEAR(h.detail, 12500, 200);
}

TEST_F(Hx711, PowerDownHoldsSckHighAndWakesWithSettling)
{
    run_ms(100);
    hx711_power(&h, 0, now_ms());
    EXPECT_TRUE(board.hx.sck);
    int before = samples;
    seen = 0;
    run_ms(500);
    EXPECT_EQ(samples, before);
    EXPECT_TRUE(board.hx.powered_down);
    EXPECT_EQ(seen & (HX711_EV_NOT_READY | HX711_EV_UNPLUGGED), 0);  // off is not a fault
    hx711_power(&h, 1, now_ms());
    EXPECT_FALSE(board.hx.sck);
    run_ms(40);
    EXPECT_EQ(samples, before);  // 50 ms settling at 80 SPS
    run_ms(30);
    EXPECT_GT(samples, before);
    EXPECT_EQ(seen & (HX711_EV_NOT_READY | HX711_EV_UNPLUGGED), 0);
}
