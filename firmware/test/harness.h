// Drives the whole firmware (struct app) on the fake board: frames in, frames out.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "app.h"
#include "fake_hal.h"
#include "snp_proto.h"

struct Frame {
    uint8_t seq;
    uint8_t msg_id;
    std::vector<uint8_t> payload;
};

class Board {
  public:
    struct app a;
    std::vector<Frame> out;  // every frame the board sent, in order
    uint8_t seq = 0;

    explicit Board(bool erase = true)
    {
        if (erase) {
            fake_reset();
        }
        app_init(&a);
    }
    void boot_again() { app_init(&a); }  // same EEPROM, a reset

    // Run the main loop for `us` of board time in `step_us` steps.
    void run(uint32_t us, uint32_t step_us = 100)
    {
        for (uint32_t t = 0; t < us; t += step_us) {
            fake_advance(step_us);
            app_poll(&a);
        }
        drain();
    }
    void drain()
    {
        snp_decoder_t d;
        pending_.insert(pending_.end(), board.tx.begin(), board.tx.end());
        board.tx.clear();
        snp_decoder_init(&d);
        size_t last_end = 0;
        for (size_t i = 0; i < pending_.size(); i++) {
            snp_frame_t f;
            snp_dec_status_t st = snp_decoder_feed(&d, pending_[i], &f);
            if (pending_[i] == 0) {
                last_end = i + 1;
            }
            if (st == SNP_DEC_FRAME) {
                out.push_back({f.seq, f.msg_id, std::vector<uint8_t>(f.payload, f.payload + f.len)});
            } else if (st == SNP_DEC_ERROR) {
                ADD_FAILURE() << "board sent a damaged frame, error " << int(f.error);
            }
        }
        pending_.erase(pending_.begin(), pending_.begin() + (long)last_end);
    }
    void send_raw(const std::vector<uint8_t> &bytes) { board.rx.insert(board.rx.end(), bytes.begin(), bytes.end()); }
    // Send one command with the next seq (or a given one); returns the seq used.
    uint8_t send(uint8_t msg_id, const uint8_t *payload, uint8_t len, int force_seq = -1)
    {
        uint8_t s = force_seq >= 0 ? (uint8_t)force_seq : seq++;
        uint8_t wire[SNP_MAX_WIRE_BYTES];
        uint8_t n = snp_frame_encode(wire, sizeof wire, s, msg_id, payload, len);
        EXPECT_GT(n, 0);
        send_raw(std::vector<uint8_t>(wire, wire + n));
        return s;
    }
    template <typename T, typename P> uint8_t cmd(uint8_t msg_id, const T &m, P pack, int force_seq = -1)
    {
        uint8_t p[SNP_MAX_PAYLOAD];
        uint8_t n = pack(&m, p);
        return send(msg_id, p, n, force_seq);
    }
    uint8_t cmd0(uint8_t msg_id, int force_seq = -1) { return send(msg_id, nullptr, 0, force_seq); }

    std::vector<Frame> of(uint8_t msg_id) const
    {
        std::vector<Frame> r;
        for (const Frame &f : out) {
            if (f.msg_id == msg_id) {
                r.push_back(f);
            }
        }
        return r;
    }
    // The latest reply (ack/nak or a typed reply) to seq s, or nullptr.
    const Frame *reply_to(uint8_t s) const
    {
        for (auto it = out.rbegin(); it != out.rend(); ++it) {
            const Frame &f = *it;
            if ((f.msg_id == SNP_MSG_ACK || f.msg_id == SNP_MSG_NAK || f.msg_id == SNP_MSG_IDENTIFY_REPLY ||
                 f.msg_id == SNP_MSG_PONG || f.msg_id == SNP_MSG_CONFIG_VALUE) &&
                !f.payload.empty() && f.payload[0] == s) {
                return &f;
            }
        }
        return nullptr;
    }
    uint8_t nak_code(uint8_t s) const
    {
        const Frame *f = reply_to(s);
        return (f && f->msg_id == SNP_MSG_NAK) ? f->payload[1] : 0xFF;
    }
    bool acked(uint8_t s) const
    {
        const Frame *f = reply_to(s);
        return f && f->msg_id == SNP_MSG_ACK;
    }
    void identify()
    {
        uint8_t s = cmd0(SNP_MSG_IDENTIFY);
        run(1000);
        ASSERT_NE(reply_to(s), nullptr);
    }

  private:
    std::vector<uint8_t> pending_;
};
