// Slew-limited moves, soft limits, stop-and-hold and the spread state machine.
#include <gtest/gtest.h>

#include "calib.h"
#include "fake_hal.h"
#include "gripper.h"

class Gripper : public ::testing::Test {
  protected:
    struct config c;
    struct gripper g;
    struct servo s = {};
    void SetUp() override
    {
        fake_reset();
        config_defaults(&c);
        gripper_init(&g);
        servo_attach(&s, 900, 2200);
    }
    // the firmware's 16-bit millisecond clock at the fake board time
    static uint16_t now_ms() { return (uint16_t)(board.now_us / 1000u); }
    void run_ms(uint32_t ms)
    {
        for (uint32_t i = 0; i < ms; i++) {
            fake_advance(1000);
            gripper_task(&g, &c, &s, now_ms());
        }
    }
    // A first move to a known aperture, finished.
    void home(uint16_t ap)
    {
        ASSERT_EQ(gripper_move(&g, &c, ap, 1000, now_ms()), SNP_ERR_OK);
        run_ms(600);
        ASSERT_EQ(g.state, SNP_GRIPPER_STATE_IDLE);
        g.ev = 0;
    }
};

TEST_F(Gripper, FirstMoveJumpsThenReportsAfterSettling)
{
    ASSERT_EQ(gripper_move(&g, &c, 3556, 10, now_ms()), SNP_ERR_OK);
    run_ms(2);
    EXPECT_EQ(board.servo_ticks, 3200);  // commanded at once: the start is unknown
    run_ms(400);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_MOVING);
    run_ms(200);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_IDLE);
    EXPECT_TRUE(g.ev & GRIPPER_EV_MOVE_DONE);
}

TEST_F(Gripper, MoveIsSlewLimited)
{
    home(0);
    // 40 mm at 20 mm/s: 2 s; halfway after 1 s.
    ASSERT_EQ(gripper_move(&g, &c, 4000, 200, now_ms()), SNP_ERR_OK);
    run_ms(1000);
    EXPECT_NEAR(g.pos, 2000, 3);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_MOVING);
    run_ms(1001);
    EXPECT_EQ(g.pos, 4000);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_IDLE);
    EXPECT_TRUE(g.ev & GRIPPER_EV_MOVE_DONE);
    EXPECT_EQ(g.done.reached, 1);
    EXPECT_NEAR(g.done.ms, 2000, 2);
    EXPECT_EQ(board.servo_ticks, calib_ticks(&c, 4000));
}

TEST_F(Gripper, ServoSpeedNeverExceedsTheLimit)
{
    home(0);
    ASSERT_EQ(gripper_move(&g, &c, 7000, 5000, now_ms()), SNP_ERR_OK);  // asks 500, config caps at 200 mm/s
    uint16_t prev = g.pos;
    for (int i = 0; i < 400; i++) {
        run_ms(1);
        EXPECT_LE(g.pos - prev, 21);  // 0.2 mm per ms (+1 rounding)
        prev = g.pos;
    }
    EXPECT_EQ(g.pos, 7000);  // 70 mm at 200 mm/s = 350 ms
}

TEST_F(Gripper, OutOfRangeMovesAreRefusedAndNothingMoves)
{
    home(1000);
    size_t writes = board.servo_writes.size();
    EXPECT_EQ(gripper_move(&g, &c, 7200, 100, now_ms()), SNP_ERR_OUT_OF_RANGE);  // > soft max 71.12
    c.v[SNP_CONFIG_KEY_SOFT_MIN_MM] = 500;
    EXPECT_EQ(gripper_move(&g, &c, 400, 100, now_ms()), SNP_ERR_OUT_OF_RANGE);
    EXPECT_EQ(gripper_move(&g, &c, 2000, 0, now_ms()), SNP_ERR_OUT_OF_RANGE);
    run_ms(50);
    EXPECT_EQ(board.servo_writes.size(), writes);
    EXPECT_EQ(g.pos, 1000);
}

TEST_F(Gripper, InconsistentCalibrationRefusesMotion)
{
    home(1000);
    c.v[SNP_CONFIG_KEY_SERVO_CAL1_US] = 2150;
    EXPECT_EQ(gripper_move(&g, &c, 2000, 100, now_ms()), SNP_ERR_BAD_STATE);
}

TEST_F(Gripper, BusyWhileMoving)
{
    home(0);
    ASSERT_EQ(gripper_move(&g, &c, 5000, 100, now_ms()), SNP_ERR_OK);
    run_ms(10);
    EXPECT_EQ(gripper_move(&g, &c, 1000, 100, now_ms()), SNP_ERR_BUSY);
}

TEST_F(Gripper, StopHoldsWhereItIs)
{
    home(0);
    ASSERT_EQ(gripper_move(&g, &c, 6000, 100, now_ms()), SNP_ERR_OK);  // 10 mm/s
    run_ms(1500);
    gripper_stop(&g, &c, &s, now_ms());
    EXPECT_NEAR(g.pos, 1500, 2);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_STOPPED);
    EXPECT_EQ(g.done.reached, 0);
    uint16_t held = board.servo_ticks;
    EXPECT_EQ(held, calib_ticks(&c, g.pos));
    run_ms(500);
    EXPECT_EQ(board.servo_ticks, held);
    EXPECT_EQ(gripper_move(&g, &c, 1000, 100, now_ms()), SNP_ERR_OK);  // usable again
}

TEST_F(Gripper, SpreadOpensToMaxBeforeClosing)
{
    home(3000);
    // open to 60 mm at 100 mm/s (0.3 s), dwell 0.2 s, close to 20 mm at 50 mm/s (0.8 s)
    ASSERT_EQ(gripper_spread(&g, &c, 6000, 1000, 200, 2000, 500, now_ms()), SNP_ERR_OK);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_SPREAD_OPEN);
    EXPECT_TRUE(g.ev & GRIPPER_EV_PHASE_OPEN);
    uint16_t widest = 0;
    bool closing_seen_before_max = false;
    for (int i = 0; i < 1400; i++) {
        run_ms(1);
        widest = std::max(widest, g.pos);
        if (g.state == SNP_GRIPPER_STATE_SPREAD_CLOSE && widest < 6000) {
            closing_seen_before_max = true;
        }
    }
    EXPECT_FALSE(closing_seen_before_max);
    EXPECT_EQ(widest, 6000);
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_IDLE);
    EXPECT_EQ(g.pos, 2000);
    EXPECT_EQ(g.ev & (GRIPPER_EV_PHASE_OPEN | GRIPPER_EV_PHASE_DWELL | GRIPPER_EV_PHASE_CLOSE | GRIPPER_EV_SPREAD_DONE),
              GRIPPER_EV_PHASE_OPEN | GRIPPER_EV_PHASE_DWELL | GRIPPER_EV_PHASE_CLOSE | GRIPPER_EV_SPREAD_DONE);
    EXPECT_NEAR(g.sp.phase_ms[0], 300, 2);
    EXPECT_NEAR(g.sp.phase_ms[1], 200, 2);
    EXPECT_NEAR(g.sp.phase_ms[2], 800, 2);
    EXPECT_EQ(g.phase[SNP_SPREAD_PHASE_DWELL].aperture, 6000);
    EXPECT_NEAR(g.phase[SNP_SPREAD_PHASE_CLOSE].ms, 500, 2);
    EXPECT_EQ(g.sp.reached_max, 1);
    EXPECT_EQ(g.sp.max_reached, 6000);
}

TEST_F(Gripper, SpreadDefaultsAreSoftLimits)
{
    home(3000);
    ASSERT_EQ(gripper_spread(&g, &c, 0, 5000, 0, 0, 5000, now_ms()), SNP_ERR_OK);
    run_ms(2000);
    EXPECT_EQ(g.sp.max_reached, 7112);
    EXPECT_EQ(g.pos, 0);
}

TEST_F(Gripper, SpreadRefusesInwardOrUnknownStart)
{
    EXPECT_EQ(gripper_spread(&g, &c, 6000, 100, 0, 0, 100, now_ms()), SNP_ERR_BAD_STATE);  // no position yet
    home(5000);
    EXPECT_EQ(gripper_spread(&g, &c, 4000, 100, 0, 0, 100, now_ms()), SNP_ERR_OUT_OF_RANGE);  // max < current
    EXPECT_EQ(gripper_spread(&g, &c, 6000, 100, 0, 6500, 100, now_ms()), SNP_ERR_OUT_OF_RANGE);  // close > max
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_IDLE);
}

TEST_F(Gripper, StopDuringSpreadReportsNotReached)
{
    home(1000);
    ASSERT_EQ(gripper_spread(&g, &c, 6000, 100, 500, 1000, 100, now_ms()), SNP_ERR_OK);
    run_ms(1000);  // 10 mm opened of 50
    gripper_stop(&g, &c, &s, now_ms());
    EXPECT_EQ(g.state, SNP_GRIPPER_STATE_STOPPED);
    EXPECT_TRUE(g.ev & GRIPPER_EV_SPREAD_DONE);
    EXPECT_EQ(g.sp.reached_max, 0);
    EXPECT_NEAR(g.sp.max_reached, 2000, 2);
    EXPECT_NEAR(g.sp.phase_ms[0], 1000, 2);
}

TEST(Servo, ClampsEveryCommandAndWritesOncePerChange)
{
    fake_reset();
    struct servo s = {};
    servo_attach(&s, 1000, 2000);
    EXPECT_FALSE(servo_is_ready(&s));
    EXPECT_EQ(servo_write_us(&s, 2500), 1);
    EXPECT_EQ(servo_read_us(&s), 2000);
    EXPECT_EQ(servo_write_us(&s, 500), 1);
    EXPECT_EQ(servo_read_us(&s), 1000);
    EXPECT_TRUE(servo_is_ready(&s));
    size_t n = board.servo_writes.size();
    EXPECT_EQ(servo_write_ticks(&s, 3001), 0);
    EXPECT_EQ(servo_write_ticks(&s, 3001), 0);
    EXPECT_EQ(board.servo_writes.size(), n + 1);
    EXPECT_EQ(board.servo_ticks, 3001);  // 1500.5 us: half-microsecond resolution
}
