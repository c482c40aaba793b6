/* One request per line, one reply per request, in order; events only go to clients
 * that subscribed. Every request is a flat JSON object with "cmd" and an optional "id"
 * echoed in the reply. The command set is documented in sim/emulator/README.md. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <simavr/avr_ioport.h>

#include "control.h"
#include "jsonl.h"

#define REPLY_MAX 2048

static void queue(ctl_client_t *cl, const char *line, bool droppable)
{
    size_t n = strlen(line);
    if (cl->out_len + n + 1 > CTL_OUT) {
        if (droppable) {
            cl->dropped_events++;
            return;
        }
        cl->out_len = 0; /* a client that never reads loses its backlog, not its replies */
    }
    memcpy(cl->out + cl->out_len, line, n);
    cl->out[cl->out_len + n] = '\n';
    cl->out_len += n + 1;
}

static void flush_client(ctl_client_t *cl)
{
    while (cl->out_len) {
        ssize_t n = send(cl->fd, cl->out, cl->out_len, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n <= 0) {
            return;
        }
        memmove(cl->out, cl->out + n, cl->out_len - (size_t)n);
        cl->out_len -= (size_t)n;
    }
}

static void drop_client(ctl_client_t *cl)
{
    close(cl->fd);
    cl->fd = -1;
    cl->in_len = cl->out_len = 0;
    cl->subs = 0;
    cl->step_pending = false;
}

static void reply_ok(char *out, const char *id, const char *fields)
{
    snprintf(out, REPLY_MAX, "{\"id\":\"%s\",\"ok\":true%s%s}", id, fields[0] ? "," : "", fields);
}

static void reply_err(char *out, const char *id, const char *msg)
{
    char esc[512];
    jl_escape(msg, esc, sizeof(esc));
    snprintf(out, REPLY_MAX, "{\"id\":\"%s\",\"ok\":false,\"error\":\"%s\"}", id, esc);
}

static void fmt_servo(const board_t *b, char *f, size_t n)
{
    servo_reading_t s;
    board_servo(b, &s);
    snprintf(f, n,
             "\"pulse_us\":%.4f,\"period_us\":%.4f,\"t_us\":%.3f,\"source\":\"%s\","
             "\"pin_pulse_us\":%.4f,\"pin_period_us\":%.4f,\"pin_agrees\":%s,"
             "\"reg_pulse_us\":%.4f,\"reg_period_us\":%.4f,\"ocr1a\":%u,\"icr1\":%u,"
             "\"frames\":%llu,\"pulse_min_us\":%.4f,\"pulse_max_us\":%.4f,\"pulse_sum_us\":%.4f,"
             "\"pulse_sumsq_us2\":%.4f,\"periods\":%llu,\"period_min_us\":%.4f,"
             "\"period_max_us\":%.4f,\"period_sum_us\":%.4f,\"period_sumsq_us2\":%.4f",
             s.pulse_us, s.period_us, s.t_us, s.source, s.pin_pulse_us, s.pin_period_us,
             s.pin_agrees ? "true" : "false", s.reg_pulse_us, s.reg_period_us, s.ocr1a, s.icr1,
             (unsigned long long)b->frames, b->fp_min, b->fp_max, b->fp_sum, b->fp_sumsq,
             (unsigned long long)b->per_n, b->per_min, b->per_max, b->per_sum, b->per_sumsq);
}

static void fmt_vibrator(const board_t *b, char *f, size_t n)
{
    const pwm_meter_t *m = &b->vib;
    double duty;
    /* Steady pin (duty 0 or 1, or timer stopped): the level is the duty. A "period" longer
     * than any PWM frame is the gap between two runs (a full-duty run is one long pulse), not
     * a frame: its width over it would read a small duty > 0 on a pin that is low. */
    bool periodic = m->period_cycles && m->period_cycles <= emu_us_to_cycles(b->avr, 50000);
    if (m->pulses && periodic && pwm_meter_active(m, 3 * m->period_cycles)) {
        duty = (double)m->high_cycles / (double)m->period_cycles;
    } else {
        duty = m->level ? 1.0 : 0.0;
    }
    snprintf(f, n, "\"duty\":%.5f,\"on\":%s,\"period_us\":%.3f,\"t_us\":%.3f", duty,
             duty > 0 ? "true" : "false", emu_cycles_to_us(b->avr, m->period_cycles),
             board_time_us(b));
}

static void fmt_hx711(const board_t *b, char *f, size_t n)
{
    const hx711_t *h = &b->hx;
    const hx711_model_t *m = &h->model;
    snprintf(f, n,
             "\"load_g\":%.6f,\"offset_counts\":%.3f,\"counts_per_g\":%.6f,\"noise_counts\":%.3f,"
             "\"drift_counts_per_s\":%.6f,\"channel_b_counts\":%.3f,\"rate_sps\":%d,"
             "\"plugged\":%s,\"powered\":%s,\"ready\":%s,\"gain\":%d,\"last_counts\":%ld,"
             "\"conversions\":%llu,\"reads\":%llu,\"power_downs\":%llu,\"desyncs\":%llu,"
             "\"overwritten\":%llu,\"woke_us\":%.3f,\"first_ready_us\":%.3f",
             h->load_g, m->offset_counts, m->counts_per_g, m->noise_counts, m->drift_counts_per_s,
             m->channel_b_counts, m->rate_sps, h->plugged ? "true" : "false",
             h->powered ? "true" : "false", h->ready ? "true" : "false",
             h->gain == HX711_A128 ? 128 : h->gain == HX711_A64 ? 64 : 32, (long)h->last_counts,
             (unsigned long long)h->conversions, (unsigned long long)h->reads,
             (unsigned long long)h->power_downs, (unsigned long long)h->desyncs,
             (unsigned long long)h->overwritten, (double)h->wake_cycle * 1e6 / h->avr->frequency,
             (double)h->first_ready_cycle * 1e6 / h->avr->frequency);
}

static void fmt_status(const control_t *c, char *f, size_t n)
{
    const board_t *b = c->b;
    const uart_bridge_t *u = &b->uart;
    snprintf(f, n,
             "\"t_us\":%.3f,\"cycle\":%llu,\"realtime\":%s,\"mhz_per_wall_s\":%.3f,"
             "\"held\":%s,\"state\":%d,\"pty\":\"%s\",\"resets\":%llu,\"last_reset\":\"%s\","
             "\"lag_events\":%llu,\"uart_rx_bytes\":%llu,\"uart_tx_bytes\":%llu,"
             "\"uart_corrupted\":%llu,\"uart_dropped\":%llu,\"uart_tx_overflow\":%llu",
             board_time_us(b), (unsigned long long)b->avr->cycle, b->realtime ? "true" : "false",
             b->mhz_per_wall_s,
             c->hold_cycle && b->avr->cycle >= c->hold_cycle ? "true" : "false", b->avr->state,
             u->slave_name, (unsigned long long)b->resets, b->last_reset,
             (unsigned long long)b->lag_events, (unsigned long long)u->rx_bytes,
             (unsigned long long)u->tx_bytes, (unsigned long long)u->corrupted,
             (unsigned long long)u->dropped, (unsigned long long)u->tx_overflow);
}

static int set_uart_fault(board_t *b, const char *line, bool corrupt, char *err)
{
    double rate = 0;
    char dir[16] = "both";
    if (!jl_num(line, "rate", &rate) || rate < 0 || rate > 1) {
        snprintf(err, 128, "rate must be a number in [0, 1]");
        return -1;
    }
    jl_str(line, "dir", dir, sizeof(dir));
    bool tb = strcmp(dir, "both") == 0 || strcmp(dir, "to_board") == 0;
    bool th = strcmp(dir, "both") == 0 || strcmp(dir, "to_host") == 0;
    if (!tb && !th) {
        snprintf(err, 128, "dir must be to_board, to_host or both");
        return -1;
    }
    if (tb) {
        *(corrupt ? &b->uart.to_board.corrupt_rate : &b->uart.to_board.drop_rate) = rate;
    }
    if (th) {
        *(corrupt ? &b->uart.to_host.corrupt_rate : &b->uart.to_host.drop_rate) = rate;
    }
    return 0;
}

static void do_fault(control_t *c, const char *line, const char *id, char *out)
{
    board_t *b = c->b;
    char name[32] = "", err[128] = "";
    jl_str(line, "name", name, sizeof(name));
    if (strcmp(name, "hx711_unplug") == 0) {
        hx711_set_plugged(&b->hx, false);
    } else if (strcmp(name, "hx711_plug") == 0) {
        hx711_set_plugged(&b->hx, true);
    } else if (strcmp(name, "reset") == 0 || strcmp(name, "brownout") == 0 ||
               strcmp(name, "power_on") == 0) {
        board_reset(b, name);
    } else if (strcmp(name, "uart_corrupt") == 0 || strcmp(name, "uart_drop") == 0) {
        if (set_uart_fault(b, line, name[5] == 'c', err) != 0) {
            reply_err(out, id, err);
            return;
        }
    } else if (strcmp(name, "clear") == 0) {
        b->uart.to_board = b->uart.to_host = (uart_faults_t){0};
        hx711_set_plugged(&b->hx, true);
    } else {
        reply_err(out, id,
                  "unknown fault; known: hx711_unplug hx711_plug reset brownout power_on "
                  "uart_corrupt uart_drop clear");
        return;
    }
    /* the board time it took effect at: a caller timing the board's reaction needs it, not
     * its own reading before the request (the board may run on between the two) */
    char f[48];
    snprintf(f, sizeof(f), "\"t_us\":%.3f", board_time_us(b));
    reply_ok(out, id, f);
}

static void do_hx711(control_t *c, const char *line, const char *id, char *out)
{
    hx711_t *h = &c->b->hx;
    hx711_model_t m = h->model;
    double v;
    if (jl_num(line, "offset_counts", &v)) {
        m.offset_counts = v;
    }
    if (jl_num(line, "counts_per_g", &v)) {
        m.counts_per_g = v;
    }
    if (jl_num(line, "noise_counts", &v)) {
        if (v < 0) {
            reply_err(out, id, "noise_counts must be >= 0");
            return;
        }
        m.noise_counts = v;
    }
    if (jl_num(line, "drift_counts_per_s", &v)) {
        m.drift_counts_per_s = v;
    }
    if (jl_num(line, "channel_b_counts", &v)) {
        m.channel_b_counts = v;
    }
    if (jl_num(line, "seed", &v)) {
        emu_rng_seed(&h->rng, (uint64_t)v);
    }
    int rate = m.rate_sps;
    if (jl_num(line, "rate_sps", &v)) {
        if (v != 10 && v != 80) {
            reply_err(out, id, "rate_sps must be 10 or 80");
            return;
        }
        rate = (int)v;
    }
    h->model = m;
    if (rate != h->model.rate_sps) {
        hx711_set_rate(h, rate);
    }
    char f[REPLY_MAX - 64];
    fmt_hx711(c->b, f, sizeof(f));
    reply_ok(out, id, f);
}

static void handle(control_t *c, ctl_client_t *cl, const char *line)
{
    board_t *b = c->b;
    char cmd[32] = "", id[64] = "", out[REPLY_MAX], f[REPLY_MAX - 64];
    double v;
    bool flag;
    f[0] = 0;
    jl_str(line, "id", id, sizeof(id));
    if (!jl_str(line, "cmd", cmd, sizeof(cmd))) {
        reply_err(out, id, "request needs a \"cmd\" string");
    } else if (strcmp(cmd, "status") == 0) {
        fmt_status(c, f, sizeof(f));
        reply_ok(out, id, f);
    } else if (strcmp(cmd, "set_load") == 0) {
        if (!jl_num(line, "g", &v)) {
            reply_err(out, id, "set_load needs \"g\" (grams)");
        } else {
            b->hx.load_g = v;
            reply_ok(out, id, "");
        }
    } else if (strcmp(cmd, "hx711") == 0) {
        do_hx711(c, line, id, out);
    } else if (strcmp(cmd, "servo") == 0) {
        if (jl_bool(line, "reset_stats", &flag) && flag) {
            fmt_servo(b, f, sizeof(f));
            board_servo_reset_stats(b);
        } else {
            fmt_servo(b, f, sizeof(f));
        }
        reply_ok(out, id, f);
    } else if (strcmp(cmd, "vibrator") == 0) {
        fmt_vibrator(b, f, sizeof(f));
        reply_ok(out, id, f);
    } else if (strcmp(cmd, "fault") == 0) {
        do_fault(c, line, id, out);
    } else if (strcmp(cmd, "pacing") == 0) {
        char mode[16] = "";
        if (jl_str(line, "mode", mode, sizeof(mode))) {
            if (strcmp(mode, "lockstep") == 0) {
                b->realtime = false;
                c->hold_cycle = b->avr->cycle ? b->avr->cycle : 1; /* hold here until advanced */
                reply_ok(out, id, "");
            } else if (strcmp(mode, "realtime") == 0 || strcmp(mode, "free") == 0) {
                b->realtime = mode[0] == 'r';
                c->hold_cycle = 0;
                board_repace(b);
                reply_ok(out, id, "");
            } else {
                reply_err(out, id, "pacing mode: realtime | free | lockstep");
            }
        } else if (!jl_bool(line, "realtime", &flag)) {
            reply_err(out, id, "pacing needs \"realtime\": true|false or \"mode\"");
        } else {
            b->realtime = flag;
            c->hold_cycle = 0;
            board_repace(b);
            reply_ok(out, id, "");
        }
    } else if (strcmp(cmd, "advance") == 0) {
        if (!jl_num(line, "us", &v) || v < 0) {
            reply_err(out, id, "advance needs \"us\" >= 0 (board microseconds)");
        } else {
            /* from the hold point if held, else from now; the reply comes when reached */
            uint64_t from = c->hold_cycle && b->avr->cycle >= c->hold_cycle ? c->hold_cycle
                                                                            : b->avr->cycle;
            c->hold_cycle = from + emu_us_to_cycles(b->avr, v);
            if (c->hold_cycle == 0) {
                c->hold_cycle = 1;
            }
            cl->step_pending = true;
            snprintf(cl->step_id, sizeof(cl->step_id), "%s", id);
            if (b->avr->cycle >= c->hold_cycle) {
                control_hold_reached(c);
            }
            return;
        }
    } else if (strcmp(cmd, "subscribe") == 0) {
        char what[32] = "";
        jl_str(line, "what", what, sizeof(what));
        unsigned s = strcmp(what, "servo") == 0 ? SUB_SERVO
                     : strcmp(what, "servo_every") == 0 ? SUB_SERVO_EVERY
                     : strcmp(what, "events") == 0 ? SUB_EVENTS : 0;
        if (!s) {
            reply_err(out, id, "subscribe \"what\": servo | servo_every | events");
        } else {
            cl->subs |= s;
            reply_ok(out, id, "");
            if (s & (SUB_SERVO | SUB_SERVO_EVERY) && b->frames) {
                /* a new subscriber learns the current pulse at once, not at the next change */
                queue(cl, out, false);
                snprintf(out, sizeof(out),
                         "{\"event\":\"servo\",\"pulse_us\":%.4f,\"period_us\":%.4f,"
                         "\"t_us\":%.3f}",
                         b->frame_pulse_us, emu_cycles_to_us(b->avr, b->servo.period_cycles),
                         b->frame_t_us);
            }
        }
    } else if (strcmp(cmd, "step_to") == 0) {
        if (!jl_num(line, "t_us", &v) || v < 0) {
            reply_err(out, id, "step_to needs \"t_us\" (board time)");
        } else {
            c->hold_cycle = emu_us_to_cycles(b->avr, v);
            if (c->hold_cycle == 0) {
                c->hold_cycle = 1;
            }
            cl->step_pending = true;
            snprintf(cl->step_id, sizeof(cl->step_id), "%s", id);
            if (b->avr->cycle >= c->hold_cycle) {
                control_hold_reached(c);
            }
            return;
        }
    } else if (strcmp(cmd, "release") == 0) {
        c->hold_cycle = 0;
        board_repace(b);
        reply_ok(out, id, "");
    } else if (strcmp(cmd, "pin") == 0) {
        char pin[8] = "";
        avr_ioport_state_t st;
        if (!jl_str(line, "pin", pin, sizeof(pin)) || strlen(pin) != 2 || pin[1] < '0' ||
            pin[1] > '7' ||
            avr_ioctl(b->avr, AVR_IOCTL_IOPORT_GETSTATE(pin[0]), &st) != 0) {
            reply_err(out, id, "pin needs \"pin\": a port letter and bit, e.g. \"B5\"");
        } else {
            unsigned bit = (unsigned)(pin[1] - '0');
            snprintf(f, sizeof(f), "\"level\":%u,\"output\":%s,\"port\":%u",
                     (unsigned)((st.pin >> bit) & 1u), (st.ddr >> bit) & 1u ? "true" : "false",
                     (unsigned)((st.port >> bit) & 1u));
            reply_ok(out, id, f);
        }
    } else if (strcmp(cmd, "eeprom_save") == 0) {
        if (board_eeprom_save(b) != 0) {
            reply_err(out, id, "eeprom save failed");
        } else {
            reply_ok(out, id, "");
        }
    } else if (strcmp(cmd, "quit") == 0) {
        c->quit = true;
        reply_ok(out, id, "");
    } else {
        reply_err(out, id, "unknown cmd; see sim/emulator/README.md");
    }
    queue(cl, out, false);
}

void control_hold_reached(control_t *c)
{
    char out[256];
    for (int i = 0; i < CTL_MAX_CLIENTS; i++) {
        ctl_client_t *cl = &c->clients[i];
        if (cl->fd >= 0 && cl->step_pending) {
            snprintf(out, sizeof(out), "{\"id\":\"%s\",\"ok\":true,\"t_us\":%.3f}", cl->step_id,
                     board_time_us(c->b));
            queue(cl, out, false);
            cl->step_pending = false;
            flush_client(cl);
        }
    }
}

int control_init(control_t *c, board_t *b, const char *path)
{
    memset(c, 0, sizeof(*c));
    c->b = b;
    c->listen_fd = -1;
    for (int i = 0; i < CTL_MAX_CLIENTS; i++) {
        c->clients[i].fd = -1;
    }
    if (!path || !path[0]) {
        return 0;
    }
    struct sockaddr_un addr = {.sun_family = AF_UNIX};
    if (strlen(path) >= sizeof(addr.sun_path)) {
        fprintf(stderr, "snp-emu: control socket path too long (max %zu)\n",
                sizeof(addr.sun_path) - 1);
        return -1;
    }
    snprintf(c->path, sizeof(c->path), "%s", path);
    snprintf(addr.sun_path, sizeof(addr.sun_path), "%s", path);
    unlink(path);
    c->listen_fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (c->listen_fd < 0 || bind(c->listen_fd, (struct sockaddr *)&addr, sizeof(addr)) != 0 ||
        listen(c->listen_fd, 8) != 0) {
        perror("snp-emu: control socket");
        return -1;
    }
    return 0;
}

void control_poll(control_t *c)
{
    if (c->listen_fd < 0) {
        return;
    }
    int fd = accept4(c->listen_fd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd >= 0) {
        int i = 0;
        while (i < CTL_MAX_CLIENTS && c->clients[i].fd >= 0) {
            i++;
        }
        if (i == CTL_MAX_CLIENTS) {
            close(fd);
        } else {
            memset(&c->clients[i], 0, sizeof(c->clients[i]));
            c->clients[i].fd = fd;
        }
    }
    for (int i = 0; i < CTL_MAX_CLIENTS; i++) {
        ctl_client_t *cl = &c->clients[i];
        if (cl->fd < 0) {
            continue;
        }
        ssize_t n = recv(cl->fd, cl->in + cl->in_len, CTL_IN - 1 - cl->in_len, MSG_DONTWAIT);
        if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
            drop_client(cl);
            continue;
        }
        if (n > 0) {
            cl->in_len += (size_t)n;
            cl->in[cl->in_len] = 0;
            char *start = cl->in, *nl;
            while ((nl = strchr(start, '\n')) != NULL) {
                *nl = 0;
                if (nl > start) {
                    handle(c, cl, start);
                }
                start = nl + 1;
            }
            size_t rest = cl->in_len - (size_t)(start - cl->in);
            if (rest == CTL_IN - 1) {
                rest = 0; /* a line longer than the buffer is garbage: drop it */
            }
            memmove(cl->in, start, rest);
            cl->in_len = rest;
        }
        flush_client(cl);
    }
}

void control_broadcast(control_t *c, unsigned subs, const char *line)
{
    for (int i = 0; i < CTL_MAX_CLIENTS; i++) {
        ctl_client_t *cl = &c->clients[i];
        if (cl->fd >= 0 && (cl->subs & subs)) {
            queue(cl, line, true);
        }
    }
}

void control_close(control_t *c)
{
    for (int i = 0; i < CTL_MAX_CLIENTS; i++) {
        if (c->clients[i].fd >= 0) {
            flush_client(&c->clients[i]);
            close(c->clients[i].fd);
        }
    }
    if (c->listen_fd >= 0) {
        close(c->listen_fd);
        unlink(c->path);
    }
}
