// The whole firmware through its wire protocol: handshake, validation, duplicates, CRC
// damage, heartbeat loss, tare and the calibration's config_saved end to end, boot reports.
#include "harness.h"

#include "calib.h"

namespace {
snp_set_aperture_t aperture(uint16_t mm_x100, uint16_t speed_x10) { return {mm_x100, speed_x10}; }
}  // namespace

TEST(App, AnnouncesAtBootWithResetCause)
{
    fake_reset();
    board.reset_flags = SNP_RESET_FLAGS_EXTERNAL;
    Board b(false);
    b.run(1000);
    ASSERT_FALSE(b.out.empty());
    EXPECT_EQ(b.out[0].msg_id, SNP_MSG_ANNOUNCE);
    snp_announce_t m;
    ASSERT_EQ(snp_unpack_announce(b.out[0].payload.data(), (uint8_t)b.out[0].payload.size(), &m), SNP_ERR_OK);
    EXPECT_EQ(m.reset_flags, SNP_RESET_FLAGS_EXTERNAL);
    EXPECT_EQ(m.schema_hash, SNP_SCHEMA_HASH);
    EXPECT_EQ(board.baud, 115200u);
    EXPECT_TRUE(board.wdt);
}

TEST(App, WatchdogResetLatchesAFaultAndBlocksMotion)
{
    fake_reset();
    board.reset_flags = SNP_RESET_FLAGS_WATCHDOG;
    Board b(false);
    b.identify();
    auto faults = b.of(SNP_MSG_FAULT);
    ASSERT_FALSE(faults.empty());
    EXPECT_EQ(faults[0].payload[0], SNP_FAULT_CODE_WATCHDOG_RESET);
    EXPECT_EQ(faults[0].payload[1], 1);  // latched
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(3000, 500), snp_pack_set_aperture);
    b.run(1000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_FAULTED);
    EXPECT_TRUE(board.servo_writes.empty());
    snp_clear_fault_t clr = {SNP_FAULT_ALL_MASK};
    s = b.cmd(SNP_MSG_CLEAR_FAULT, clr, snp_pack_clear_fault);
    b.run(1000);
    EXPECT_TRUE(b.acked(s));
    s = b.cmd(SNP_MSG_SET_APERTURE, aperture(3000, 500), snp_pack_set_aperture);
    b.run(1000);
    EXPECT_TRUE(b.acked(s));
}

TEST(App, BlankEepromIsReportedButNotLatched)
{
    Board b;
    b.identify();
    auto faults = b.of(SNP_MSG_FAULT);
    ASSERT_EQ(faults.size(), 1u);
    EXPECT_EQ(faults[0].payload[0], SNP_FAULT_CODE_CONFIG_CORRUPT);
    EXPECT_EQ(faults[0].payload[1], 0);
    EXPECT_EQ(snp_get_i32(&faults[0].payload[4]), CONFIG_LOAD_BLANK);
    EXPECT_FALSE(b.a.safe);
}

TEST(App, CorruptEepromLatchesConfigFault)
{
    Board b;
    b.identify();
    uint8_t s = b.cmd0(SNP_MSG_CONFIG_SAVE);
    b.run(400000, 1000);
    ASSERT_TRUE(b.acked(s));
    board.eeprom[10] ^= 0x40;
    Board again(false);
    again.identify();
    auto faults = again.of(SNP_MSG_FAULT);
    ASSERT_FALSE(faults.empty());
    EXPECT_EQ(faults[0].payload[0], SNP_FAULT_CODE_CONFIG_CORRUPT);
    EXPECT_EQ(faults[0].payload[1], 1);
    EXPECT_EQ(snp_get_i32(&faults[0].payload[4]), CONFIG_LOAD_BAD_CRC);
    EXPECT_TRUE(again.a.safe);
}

TEST(App, CommandsBeforeIdentifyAreRefused)
{
    Board b;
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(3000, 500), snp_pack_set_aperture);
    b.run(1000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_NOT_SYNCED);
    EXPECT_TRUE(board.servo_writes.empty());
}

TEST(App, BootOutputStartsWithADelimiter)
{
    Board b;
    fake_advance(100);
    app_poll(&b.a);
    ASSERT_GE(board.tx.size(), 2u);
    EXPECT_EQ(board.tx[0], 0);  // a frame cut short by the reset cannot swallow the announce
    EXPECT_NE(board.tx[1], 0);
    b.drain();
    ASSERT_FALSE(b.out.empty());
    EXPECT_EQ(b.out[0].msg_id, SNP_MSG_ANNOUNCE);
}

TEST(App, IdentifyReportsVersionsAndBoard)
{
    Board b;
    uint8_t s = b.cmd0(SNP_MSG_IDENTIFY);
    b.run(1000);
    const Frame *f = b.reply_to(s);
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(f->msg_id, SNP_MSG_IDENTIFY_REPLY);
    snp_identify_reply_t m;
    ASSERT_EQ(snp_unpack_identify_reply(f->payload.data(), (uint8_t)f->payload.size(), &m), SNP_ERR_OK);
    EXPECT_EQ(m.protocol_version, SNP_PROTOCOL_VERSION);
    EXPECT_EQ(m.schema_hash, SNP_SCHEMA_HASH);
    EXPECT_EQ(m.board_type, SNP_BOARD_TYPE_UNO_ATMEGA328P);
    EXPECT_EQ(m.rx_buffer_bytes, 64);
    EXPECT_TRUE(m.capabilities & SNP_CAPABILITY_SPREAD);
    EXPECT_TRUE(m.capabilities & SNP_CAPABILITY_VIBRATOR);
}

TEST(App, MoveIsAckedThenDoneAtTheCalibratedPulse)
{
    Board b;
    b.identify();
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(3556, 500), snp_pack_set_aperture);
    b.run(2000);
    EXPECT_TRUE(b.acked(s));
    EXPECT_TRUE(b.of(SNP_MSG_MOVE_DONE).empty());
    b.run(600000, 1000);
    auto done = b.of(SNP_MSG_MOVE_DONE);
    ASSERT_EQ(done.size(), 1u);
    snp_move_done_t m;
    ASSERT_EQ(snp_unpack_move_done(done[0].payload.data(), (uint8_t)done[0].payload.size(), &m), SNP_ERR_OK);
    EXPECT_EQ(m.aperture_mm_x100, 3556);
    EXPECT_EQ(m.reached, 1);
    EXPECT_EQ(board.servo_ticks, 3200);  // 1600 us: the pong reports it (protocol 3)
    snp_ping_t p = {1};
    b.cmd(SNP_MSG_PING, p, snp_pack_ping);
    b.run(2000);
    snp_pong_t pong;
    auto pongs = b.of(SNP_MSG_PONG);
    ASSERT_EQ(pongs.size(), 1u);
    ASSERT_EQ(snp_unpack_pong(pongs[0].payload.data(), (uint8_t)pongs[0].payload.size(), &pong), SNP_ERR_OK);
    EXPECT_EQ(pong.pulse_us, 1600);
    EXPECT_EQ(pong.aperture_mm_x100, 3556);
}

TEST(App, OutOfRangeIsNakedAndNothingMoves)
{
    Board b;
    b.identify();
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(7500, 500), snp_pack_set_aperture);  // > 71.12 mm soft max
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_OUT_OF_RANGE);
    uint8_t bad[4] = {0x10, 0x27, 0x00, 0x00};  // 100 mm: beyond the spec range, speed 0
    s = b.send(SNP_MSG_SET_APERTURE, bad, sizeof bad);
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_OUT_OF_RANGE);
    s = b.send(SNP_MSG_SET_APERTURE, bad, 3);  // wrong length
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_BAD_LENGTH);
    s = b.cmd0(77);
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_UNKNOWN_MSG);
    s = b.cmd0(SNP_MSG_PONG);
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_BAD_DIRECTION);
    EXPECT_TRUE(board.servo_writes.empty());
}

TEST(App, CorruptFrameIsNakedOnceAndNotExecuted)
{
    Board b;
    b.identify();
    uint8_t p[SNP_MAX_PAYLOAD];
    snp_set_aperture_t m = aperture(3000, 500);
    uint8_t wire[SNP_MAX_WIRE_BYTES];
    uint8_t n = snp_frame_encode(wire, sizeof wire, b.seq, SNP_MSG_SET_APERTURE, p, snp_pack_set_aperture(&m, p));
    std::vector<uint8_t> bytes(wire, wire + n);
    bytes[3] ^= 0x04;  // one bit flipped: CRC fails
    b.send_raw(bytes);
    b.send_raw({0x11, 0x22, 0x00, 0x33, 0x00});  // more garbage in the same episode
    b.run(5000);
    EXPECT_EQ(b.of(SNP_MSG_NAK).size(), 1u);
    EXPECT_TRUE(board.servo_writes.empty());
    // The retransmission with the same seq executes.
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, m, snp_pack_set_aperture);
    b.run(2000);
    EXPECT_TRUE(b.acked(s));
    EXPECT_FALSE(board.servo_writes.empty());
}

TEST(App, DuplicateSeqIsNotExecutedTwice)
{
    Board b;
    b.identify();
    b.cmd(SNP_MSG_SET_APERTURE, aperture(3000, 500), snp_pack_set_aperture);
    b.run(700000, 1000);  // first move done
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(5000, 500), snp_pack_set_aperture);
    b.run(600000, 1000);
    ASSERT_EQ(b.of(SNP_MSG_MOVE_DONE).size(), 2u);
    b.cmd(SNP_MSG_SET_APERTURE, aperture(5000, 500), snp_pack_set_aperture, s);  // ack lost: resent
    b.run(600000, 1000);
    EXPECT_EQ(b.of(SNP_MSG_MOVE_DONE).size(), 2u);
    auto acks = b.of(SNP_MSG_ACK);
    ASSERT_FALSE(acks.empty());
    EXPECT_EQ(acks.back().payload[0], s);
    EXPECT_EQ(acks.back().payload[1], 1);  // duplicate
}

TEST(App, DuplicateOfARefusedCommandGetsTheSameNak)
{
    Board b;
    b.identify();
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(7500, 500), snp_pack_set_aperture);
    b.run(2000);
    b.cmd(SNP_MSG_SET_APERTURE, aperture(7500, 500), snp_pack_set_aperture, s);
    b.run(2000);
    auto naks = b.of(SNP_MSG_NAK);
    ASSERT_EQ(naks.size(), 2u);
    EXPECT_EQ(naks[1].payload[1], SNP_ERR_OUT_OF_RANGE);
    EXPECT_TRUE(b.of(SNP_MSG_ACK).empty());
}

TEST(App, SeqGapIsNakedWithTheExpectedSeq)
{
    Board b;
    b.identify();
    uint8_t expected = b.seq;
    b.cmd(SNP_MSG_SET_APERTURE, aperture(3000, 500), snp_pack_set_aperture, expected + 2);
    b.run(2000);
    auto naks = b.of(SNP_MSG_NAK);
    ASSERT_EQ(naks.size(), 1u);
    EXPECT_EQ(naks[0].payload[1], SNP_ERR_SEQ_GAP);
    EXPECT_EQ(naks[0].payload[2], expected);
    EXPECT_TRUE(board.servo_writes.empty());
}

TEST(App, HeartbeatLossStopsEverythingUntilCleared)
{
    Board b;
    b.identify();
    b.cmd(SNP_MSG_SET_APERTURE, aperture(1000, 500), snp_pack_set_aperture);
    b.run(700000, 1000);
    snp_vibrate_t vib = {80, 10000};
    b.cmd(SNP_MSG_VIBRATE, vib, snp_pack_vibrate);
    b.cmd(SNP_MSG_SET_APERTURE, aperture(7000, 50), snp_pack_set_aperture);  // slow: 5 mm/s
    b.run(500000, 1000);
    EXPECT_GT(board.vib_duty, 0);
    ASSERT_EQ(b.a.grip.state, SNP_GRIPPER_STATE_MOVING);
    b.run(2000000, 1000);  // silence beyond the 2 s default timeout
    EXPECT_EQ(board.vib_duty, 0);
    EXPECT_EQ(b.a.grip.state, SNP_GRIPPER_STATE_FAULTED);
    uint16_t held = board.servo_ticks;
    b.run(500000, 1000);
    EXPECT_EQ(board.servo_ticks, held);  // holding, not moving on
    bool reported = false;
    for (const Frame &f : b.of(SNP_MSG_FAULT)) {
        reported |= f.payload[0] == SNP_FAULT_CODE_HEARTBEAT_LOSS && f.payload[1] == 1;
    }
    EXPECT_TRUE(reported);
    auto done = b.of(SNP_MSG_MOVE_DONE);
    ASSERT_FALSE(done.empty());
    EXPECT_EQ(done.back().payload[2], 0);  // interrupted move: not reached (aperture u16, reached)
    uint8_t s = b.cmd(SNP_MSG_SET_APERTURE, aperture(2000, 500), snp_pack_set_aperture);
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_FAULTED);
    snp_clear_fault_t clr = {SNP_FAULT_BIT(SNP_FAULT_CODE_HEARTBEAT_LOSS)};
    s = b.cmd(SNP_MSG_CLEAR_FAULT, clr, snp_pack_clear_fault);
    b.run(2000);
    EXPECT_TRUE(b.acked(s));
    EXPECT_EQ(b.a.grip.state, SNP_GRIPPER_STATE_STOPPED);
    s = b.cmd(SNP_MSG_SET_APERTURE, aperture(2000, 500), snp_pack_set_aperture);
    b.run(2000);
    EXPECT_TRUE(b.acked(s));
}

TEST(App, PingsKeepTheLinkAlive)
{
    Board b;
    b.identify();
    for (int i = 0; i < 10; i++) {
        snp_ping_t p = {(uint16_t)i};
        b.cmd(SNP_MSG_PING, p, snp_pack_ping);
        b.run(1000000, 1000);
    }
    EXPECT_FALSE(b.a.safe);
    auto pongs = b.of(SNP_MSG_PONG);
    ASSERT_EQ(pongs.size(), 10u);
    // the pong is the board's heartbeat: time, gripper state, faults, aperture, target, pulse
    snp_pong_t m;
    ASSERT_EQ(snp_unpack_pong(pongs[9].payload.data(), (uint8_t)pongs[9].payload.size(), &m), SNP_ERR_OK);
    EXPECT_EQ(m.token, 9u);
    EXPECT_GT(m.t_us, 9000000u);  // the board time at send: 10 pings 1 s apart
    EXPECT_LE(m.t_us, b.a.now_us);
    EXPECT_EQ(m.state, b.a.grip.state);
    EXPECT_EQ(m.faults, b.a.faults.active);
    EXPECT_EQ(m.streaming, 0u);
}

TEST(App, TareIsAckedAtOnceAndDoneWhenAveraged)
{
    Board b;
    b.identify();
    board.hx.value = 4321;
    snp_tare_t t = {8};
    uint8_t s = b.cmd(SNP_MSG_TARE, t, snp_pack_tare);
    b.run(5000);
    EXPECT_TRUE(b.acked(s));
    EXPECT_TRUE(b.of(SNP_MSG_TARE_DONE).empty());
    b.run(200000, 500);  // 8 samples at 80 SPS: 100 ms after settling
    auto done = b.of(SNP_MSG_TARE_DONE);
    ASSERT_EQ(done.size(), 1u);
    snp_tare_done_t m;
    ASSERT_EQ(snp_unpack_tare_done(done[0].payload.data(), (uint8_t)done[0].payload.size(), &m), SNP_ERR_OK);
    EXPECT_EQ(m.status, SNP_ERR_OK);
    EXPECT_EQ(m.offset_counts, 4321);
    EXPECT_EQ(m.n_samples, 8);
    EXPECT_EQ(b.a.cfg.v[SNP_CONFIG_KEY_LOADCELL_OFFSET_COUNTS], 4321);
    EXPECT_EQ(board.eeprom_writes, 0u);  // tare does not wear the EEPROM
}

TEST(App, ConfigSavedIsSentOnceTheImageIsInEeprom)
{
    // Scale calibration as the host does it since protocol 2: tare, then counts/g computed on the
    // host, stored with config_set + config_save; config_saved means "survives a power cycle".
    Board b;
    b.identify();
    board.hx.value = 1000;
    snp_tare_t t = {4};
    b.cmd(SNP_MSG_TARE, t, snp_pack_tare);
    b.run(200000, 500);
    snp_config_set_t cpg = {SNP_CONFIG_KEY_LOADCELL_COUNTS_PER_G, 333000};
    b.cmd(SNP_MSG_CONFIG_SET, cpg, snp_pack_config_set);
    uint8_t s = b.cmd0(SNP_MSG_CONFIG_SAVE);
    b.run(2000);
    EXPECT_TRUE(b.acked(s));  // acked at start
    EXPECT_TRUE(b.of(SNP_MSG_CONFIG_SAVED).empty());
    b.run(600000, 1000);
    auto saved = b.of(SNP_MSG_CONFIG_SAVED);
    ASSERT_EQ(saved.size(), 1u);
    EXPECT_TRUE(saved[0].payload.empty());
    struct config c;
    ASSERT_EQ(config_load(&c), CONFIG_LOAD_OK);  // what a power cycle would read
    EXPECT_EQ(c.v[SNP_CONFIG_KEY_LOADCELL_COUNTS_PER_G], 333000);
    EXPECT_EQ(c.v[SNP_CONFIG_KEY_LOADCELL_OFFSET_COUNTS], 1000);  // the tare's offset
    b.run(600000, 1000);
    EXPECT_EQ(b.of(SNP_MSG_CONFIG_SAVED).size(), 1u);  // once per config_save
}

TEST(App, TareOfAMovingLoadIsRefused)
{
    Board b;
    b.identify();
    board.hx.value = 100;
    snp_tare_t t = {8};
    b.cmd(SNP_MSG_TARE, t, snp_pack_tare);
    b.run(80000, 500);
    board.hx.value = 100 + (1 << 21) + 1;  // the load moved by more than 2^21 counts
    b.run(200000, 500);
    auto done = b.of(SNP_MSG_TARE_DONE);
    ASSERT_EQ(done.size(), 1u);
    EXPECT_EQ(done[0].payload[0], SNP_ERR_OUT_OF_RANGE);
    EXPECT_EQ(b.a.cfg.v[SNP_CONFIG_KEY_LOADCELL_OFFSET_COUNTS], 0);  // unchanged default
}

TEST(App, StreamsEverySampleWithContiguousIndices)
{
    Board b;
    b.identify();
    snp_scale_start_t st = {80, SNP_HX711_GAIN_A128, 8};
    b.cmd(SNP_MSG_SCALE_START, st, snp_pack_scale_start);
    b.run(2000000, 500);
    uint32_t next = 0, total = 0;
    for (const Frame &f : b.of(SNP_MSG_SAMPLE_BATCH)) {
        snp_sample_batch_t m;
        ASSERT_EQ(snp_unpack_sample_batch(f.payload.data(), (uint8_t)f.payload.size(), &m), SNP_ERR_OK);
        EXPECT_EQ(m.first_index, next);
        next += m.samples_count;
        total += m.samples_count;
    }
    EXPECT_NEAR(total, 2 * 80 - 4, 10);  // 2 s at 80 SPS, less the wake-up settling after scale_start
}

TEST(App, UnpluggedHx711IsAFaultWithin200ms)
{
    Board b;
    b.identify();
    snp_scale_start_t st = {80, SNP_HX711_GAIN_A128, 4};
    b.cmd(SNP_MSG_SCALE_START, st, snp_pack_scale_start);
    b.run(500000, 500);
    uint32_t t0 = board.now_us;
    board.hx.plugged = false;
    uint32_t seen_at = 0;
    for (int i = 0; i < 400 && !seen_at; i++) {
        b.run(500, 500);
        for (const Frame &f : b.of(SNP_MSG_FAULT)) {
            if (f.payload[0] == SNP_FAULT_CODE_HX711_UNPLUGGED) {
                seen_at = board.now_us;
            }
        }
    }
    ASSERT_NE(seen_at, 0u);
    EXPECT_LT(seen_at - t0, 200000u);
    EXPECT_TRUE(b.a.safe);
}

TEST(App, SpreadReportsPhasesInOrder)
{
    Board b;
    b.identify();
    b.cmd(SNP_MSG_SET_APERTURE, aperture(2000, 500), snp_pack_set_aperture);
    b.run(700000, 1000);
    snp_spread_t sp = {6000, 1000, 300, 1000, 1000};
    uint8_t s = b.cmd(SNP_MSG_SPREAD, sp, snp_pack_spread);
    b.run(1500000, 1000);
    EXPECT_TRUE(b.acked(s));
    std::vector<uint8_t> order;
    for (const Frame &f : b.out) {
        if (f.msg_id == SNP_MSG_SPREAD_PHASE_EVENT) {
            order.push_back(f.payload[0]);
        } else if (f.msg_id == SNP_MSG_SPREAD_DONE) {
            order.push_back(0xDD);
        }
    }
    EXPECT_EQ(order, (std::vector<uint8_t>{SNP_SPREAD_PHASE_OPEN, SNP_SPREAD_PHASE_DWELL, SNP_SPREAD_PHASE_CLOSE, 0xDD}));
    snp_spread_done_t m;
    auto done = b.of(SNP_MSG_SPREAD_DONE);
    ASSERT_EQ(snp_unpack_spread_done(done[0].payload.data(), (uint8_t)done[0].payload.size(), &m), SNP_ERR_OK);
    EXPECT_EQ(m.max_reached_mm_x100, 6000);
    EXPECT_EQ(m.final_mm_x100, 1000);
    EXPECT_EQ(m.reached_max, 1);
    EXPECT_NEAR(m.open_s_x1000, 400, 3);
    EXPECT_NEAR(m.dwell_s_x1000, 300, 3);
    EXPECT_NEAR(m.close_s_x1000, 500, 3);
}

TEST(App, VibratorTurnsItselfOff)
{
    Board b;
    b.identify();
    snp_vibrate_t v = {50, 300};
    b.cmd(SNP_MSG_VIBRATE, v, snp_pack_vibrate);
    b.run(100000, 1000);
    EXPECT_EQ(board.vib_pin, 5);
    EXPECT_EQ(board.vib_duty, 128);
    b.run(250000, 1000);
    EXPECT_EQ(board.vib_duty, 0);
    auto done = b.of(SNP_MSG_VIBRATE_DONE);
    ASSERT_EQ(done.size(), 1u);
    EXPECT_EQ(done[0].payload[2], 0);  // ran its full time
}

TEST(App, MovingTheVibratorPinEndsARunAndReportsIt)
{
    Board b;
    b.identify();
    snp_vibrate_t v = {50, 10000};
    b.cmd(SNP_MSG_VIBRATE, v, snp_pack_vibrate);
    b.run(100000, 1000);
    ASSERT_EQ(board.vib_duty, 128);
    snp_config_set_t set = {SNP_CONFIG_KEY_VIBRATOR_PIN, 6};
    uint8_t s = b.cmd(SNP_MSG_CONFIG_SET, set, snp_pack_config_set);
    b.run(20000, 1000);
    ASSERT_NE(b.reply_to(s), nullptr);
    EXPECT_EQ(b.reply_to(s)->msg_id, SNP_MSG_CONFIG_VALUE);
    EXPECT_EQ(board.vib_duty, 0);
    auto done = b.of(SNP_MSG_VIBRATE_DONE);
    ASSERT_EQ(done.size(), 1u);        // the run that was cut short is reported, not lost
    EXPECT_EQ(done[0].payload[2], 1);  // stopped early
    s = b.cmd(SNP_MSG_VIBRATE, v, snp_pack_vibrate);
    b.run(20000, 1000);
    EXPECT_TRUE(b.acked(s));
    EXPECT_EQ(board.vib_pin, 6);
    EXPECT_EQ(board.vib_duty, 128);
}

TEST(App, ConfigSetGetAndPinValidation)
{
    Board b;
    b.identify();
    snp_config_set_t set = {SNP_CONFIG_KEY_MAX_SPEED_MM_S, 1000};
    uint8_t s = b.cmd(SNP_MSG_CONFIG_SET, set, snp_pack_config_set);
    b.run(2000);
    const Frame *f = b.reply_to(s);
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->msg_id, SNP_MSG_CONFIG_VALUE);
    EXPECT_EQ(snp_get_i32(&f->payload[2]), 1000);
    set = {SNP_CONFIG_KEY_VIBRATOR_PIN, 9};  // the servo pin
    s = b.cmd(SNP_MSG_CONFIG_SET, set, snp_pack_config_set);
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_OUT_OF_RANGE);
    EXPECT_EQ(b.a.cfg.v[SNP_CONFIG_KEY_VIBRATOR_PIN], 5);
    snp_config_get_t get = {SNP_CONFIG_KEY_VIBRATOR_PIN};
    s = b.cmd(SNP_MSG_CONFIG_GET, get, snp_pack_config_get);
    b.run(2000);
    f = b.reply_to(s);
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(snp_get_i32(&f->payload[2]), 5);
}

TEST(App, InconsistentTableIsNotSaved)
{
    Board b;
    b.identify();
    snp_config_set_t set = {SNP_CONFIG_KEY_SERVO_CAL1_US, 2150};
    b.cmd(SNP_MSG_CONFIG_SET, set, snp_pack_config_set);
    uint8_t s = b.cmd0(SNP_MSG_CONFIG_SAVE);
    b.run(100000, 1000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_OUT_OF_RANGE);
    EXPECT_EQ(board.eeprom_writes, 0u);
    s = b.cmd(SNP_MSG_SET_APERTURE, aperture(2000, 500), snp_pack_set_aperture);
    b.run(2000);
    EXPECT_EQ(b.nak_code(s), SNP_ERR_BAD_STATE);
}
