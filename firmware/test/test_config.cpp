// EEPROM layout, CRC, fallbacks and the non-blocking writer.
#include <gtest/gtest.h>

#include <cstring>

#include "config.h"
#include "fake_hal.h"

namespace {
// Run the writer to completion the way the main loop does; returns the number of polls.
int save(struct config *c)
{
    struct config_writer w = {};
    config_save_start(&w, c);
    int polls = 0;
    while (true) {
        uint32_t before = board.eeprom_writes;
        uint8_t done = config_save_poll(&w, c);
        EXPECT_LE(board.eeprom_writes - before, 1u) << "more than one EEPROM write per poll";
        polls++;
        if (done) {
            return polls;
        }
        fake_advance(500);
        if (polls > 100000) {
            ADD_FAILURE() << "writer never finished";
            return polls;
        }
    }
}
}  // namespace

class Config : public ::testing::Test {
  protected:
    void SetUp() override { fake_reset(); }
};

TEST_F(Config, BlankEepromLoadsDefaultsAndSaysBlank)
{
    struct config c;
    EXPECT_EQ(config_load(&c), CONFIG_LOAD_BLANK);
    EXPECT_EQ(c.v[SNP_CONFIG_KEY_BAUD_RATE], 115200);
    EXPECT_EQ(c.v[SNP_CONFIG_KEY_SERVO_CAL2_MM], 7112);
}

TEST_F(Config, SavedConfigLoadsBack)
{
    struct config c;
    config_defaults(&c);
    c.v[SNP_CONFIG_KEY_LOADCELL_COUNTS_PER_G] = -123456;
    c.v[SNP_CONFIG_KEY_HEARTBEAT_TIMEOUT_S] = 750;
    save(&c);
    EXPECT_EQ(board.eeprom[0], CONFIG_MAGIC0);
    EXPECT_EQ(board.eeprom[2], CONFIG_LAYOUT_VERSION);
    struct config d;
    EXPECT_EQ(config_load(&d), CONFIG_LOAD_OK);
    EXPECT_EQ(std::memcmp(&c, &d, sizeof c), 0);
}

TEST_F(Config, SecondSaveOnlyWritesChangedBytes)
{
    struct config c;
    config_defaults(&c);
    save(&c);
    uint32_t before = board.eeprom_writes;
    c.v[SNP_CONFIG_KEY_LOADCELL_OFFSET_COUNTS] = 5;  // one byte of data changes, plus the CRC
    save(&c);
    EXPECT_LE(board.eeprom_writes - before, 3u);
}

TEST_F(Config, CorruptByteFallsBackToDefaults)
{
    struct config c;
    config_defaults(&c);
    c.v[SNP_CONFIG_KEY_MAX_SPEED_MM_S] = 100;
    save(&c);
    board.eeprom[CONFIG_HEADER_BYTES + 4 * SNP_CONFIG_KEY_MAX_SPEED_MM_S] ^= 0x01;
    struct config d;
    EXPECT_EQ(config_load(&d), CONFIG_LOAD_BAD_CRC);
    EXPECT_EQ(d.v[SNP_CONFIG_KEY_MAX_SPEED_MM_S], snp_config_default(SNP_CONFIG_KEY_MAX_SPEED_MM_S));
}

TEST_F(Config, OldLayoutFallsBackToDefaults)
{
    struct config c;
    config_defaults(&c);
    save(&c);
    board.eeprom[2] = CONFIG_LAYOUT_VERSION + 1;
    EXPECT_EQ(config_load(&c), CONFIG_LOAD_OLD_LAYOUT);
    board.eeprom[2] = CONFIG_LAYOUT_VERSION;
    board.eeprom[3] = SNP_CONFIG_KEY_COUNT - 1;  // written by a build with fewer keys
    EXPECT_EQ(config_load(&c), CONFIG_LOAD_OLD_LAYOUT);
}

TEST_F(Config, CrcValidButInconsistentTableIsRefused)
{
    struct config c;
    config_defaults(&c);
    c.v[SNP_CONFIG_KEY_SERVO_CAL1_US] = 2300;  // breaks monotonicity, CRC will be right
    save(&c);
    struct config d;
    EXPECT_EQ(config_load(&d), CONFIG_LOAD_INCONSISTENT);
    EXPECT_EQ(d.v[SNP_CONFIG_KEY_SERVO_CAL1_US], 1600);
}

TEST_F(Config, ChangeDuringSaveIsPersistedConsistently)
{
    struct config c;
    config_defaults(&c);
    struct config_writer w = {};
    config_save_start(&w, &c);
    for (int i = 0; i < 10; i++) {
        config_save_poll(&w, &c);
        fake_advance(4000);
    }
    c.v[SNP_CONFIG_KEY_SERVO_CAL0_US] = 2150;  // bytes the writer already passed
    while (!config_save_poll(&w, &c)) {
        fake_advance(4000);
    }
    struct config d;
    ASSERT_EQ(config_load(&d), CONFIG_LOAD_OK);
    EXPECT_EQ(d.v[SNP_CONFIG_KEY_SERVO_CAL0_US], 2150);
}

TEST_F(Config, SetChecksRangePerKey)
{
    struct config c;
    config_defaults(&c);
    EXPECT_EQ(config_set(&c, SNP_CONFIG_KEY_MAX_SPEED_MM_S, 0), SNP_ERR_OUT_OF_RANGE);
    EXPECT_EQ(c.v[SNP_CONFIG_KEY_MAX_SPEED_MM_S], 2000);
    EXPECT_EQ(config_set(&c, SNP_CONFIG_KEY_MAX_SPEED_MM_S, 500), SNP_ERR_OK);
    EXPECT_EQ(config_set(&c, SNP_CONFIG_KEY_COUNT, 1), SNP_ERR_OUT_OF_RANGE);
}

TEST_F(Config, PinsMustBeUsable)
{
    struct config c;
    config_defaults(&c);
    EXPECT_EQ(config_pins_ok(&c), SNP_ERR_OK);
    c.v[SNP_CONFIG_KEY_VIBRATOR_PIN] = 7;  // not a Timer0 PWM pin
    EXPECT_NE(config_pins_ok(&c), SNP_ERR_OK);
    c.v[SNP_CONFIG_KEY_VIBRATOR_PIN] = 3;  // HX711 SCK
    EXPECT_NE(config_pins_ok(&c), SNP_ERR_OK);
    c.v[SNP_CONFIG_KEY_VIBRATOR_PIN] = 6;  // OC0A
    EXPECT_EQ(config_pins_ok(&c), SNP_ERR_OK);
    c.v[SNP_CONFIG_KEY_VIBRATOR_PIN] = -1;  // none
    EXPECT_EQ(config_pins_ok(&c), SNP_ERR_OK);
}
