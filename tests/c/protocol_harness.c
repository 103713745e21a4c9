/* Test driver for hil/firmware/protocol.c on the host (tests/test_protocol_c.py). Reads commands
 * on stdin, one per line, and answers on stdout, so one process serves a whole test:
 *   E <version> <type> <seq> <timestamp> <payload fields...>   -> hex of the wire bytes
 *   D <hex bytes>        -> feeds them to the decoder; one "F <version> <type> <seq> <ts> <fields...>"
 *                           line per decoded frame, then "."
 *   S                    -> "S ok length cobs crc version type bytes_discarded last_foreign_version last_foreign_type last_foreign_seq"
 * Payload fields are in the order of hil/protocol/messages.py's dataclasses. */
#include <stdio.h>
#include <stdlib.h>

#include "protocol.h"

static long long rd(void)
{
    long long v = 0;
    if (scanf("%lld", &v) != 1) { fprintf(stderr, "harness: expected a number\n"); exit(2); }
    return v;
}

static void encode_line(void)
{
    hp_msg_t m;
    uint8_t out[HP_MAX_WIRE];
    size_t n, i;
    m.version = (uint8_t)rd(); m.type = (uint8_t)rd(); m.seq = (uint16_t)rd(); m.timestamp_us = (uint32_t)rd();
    switch (m.type) {
    case HP_INFO: {
        hp_info_t *x = &m.u.info;
        x->fw_major = (uint8_t)rd(); x->fw_minor = (uint8_t)rd(); x->fw_patch = (uint8_t)rd();
        x->encoder_cpr = (uint32_t)rd(); x->servo_model = (uint16_t)rd(); x->servo_center = (uint16_t)rd();
        x->servo_min = (uint16_t)rd(); x->servo_max = (uint16_t)rd(); x->servo_max_count = (uint16_t)rd();
        x->servo_range_cdeg = (uint16_t)rd(); x->tick_us = (uint32_t)rd(); x->watchdog_ticks = (uint8_t)rd();
        x->torque_off_ms = (uint16_t)rd(); x->boot_id = (uint32_t)rd(); x->ref_type = (uint8_t)rd(); x->ref_seq = (uint16_t)rd();
        break;
    }
    case HP_TELEMETRY: {
        hp_telemetry_t *x = &m.u.telemetry;
        x->tick = (uint32_t)rd(); x->encoder = (int32_t)rd(); x->servo_position = (uint16_t)rd();
        x->servo_speed = (int16_t)rd(); x->servo_load = (int16_t)rd(); x->goal_position = (uint16_t)rd();
        x->status = (uint16_t)rd(); x->servo_error = (uint8_t)rd(); x->last_cmd_seq = (uint16_t)rd();
        x->last_cmd_age_us = (uint16_t)rd();
        break;
    }
    case HP_SETPOINT: m.u.setpoint.goal_position = (uint16_t)rd(); m.u.setpoint.answers_tick = (uint32_t)rd(); break;
    case HP_MODE: m.u.mode.mode = (uint8_t)rd(); break;
    case HP_ACK: m.u.ack.acked_type = (uint8_t)rd(); m.u.ack.acked_seq = (uint16_t)rd(); break;
    case HP_ERROR:
        m.u.error.code = (uint8_t)rd(); m.u.error.ref_type = (uint8_t)rd();
        m.u.error.ref_seq = (uint16_t)rd(); m.u.error.detail = (int32_t)rd();
        break;
    default: break;
    }
    n = hp_encode(&m, out, sizeof out);
    for (i = 0; i < n; ++i) printf("%02x", out[i]);
    printf("\n");
}

static void print_msg(const hp_msg_t *m)
{
    printf("F %u %u %u %lu", m->version, m->type, m->seq, (unsigned long)m->timestamp_us);
    switch (m->type) {
    case HP_INFO: {
        const hp_info_t *x = &m->u.info;
        printf(" %u %u %u %lu %u %u %u %u %u %u %lu %u %u %lu %u %u", x->fw_major, x->fw_minor, x->fw_patch,
               (unsigned long)x->encoder_cpr, x->servo_model, x->servo_center, x->servo_min, x->servo_max,
               x->servo_max_count, x->servo_range_cdeg, (unsigned long)x->tick_us, x->watchdog_ticks,
               x->torque_off_ms, (unsigned long)x->boot_id, x->ref_type, x->ref_seq);
        break;
    }
    case HP_TELEMETRY: {
        const hp_telemetry_t *x = &m->u.telemetry;
        printf(" %lu %ld %u %d %d %u %u %u %u %u", (unsigned long)x->tick, (long)x->encoder, x->servo_position,
               x->servo_speed, x->servo_load, x->goal_position, x->status, x->servo_error, x->last_cmd_seq,
               x->last_cmd_age_us);
        break;
    }
    case HP_SETPOINT: printf(" %u %lu", m->u.setpoint.goal_position, (unsigned long)m->u.setpoint.answers_tick); break;
    case HP_MODE: printf(" %u", m->u.mode.mode); break;
    case HP_ACK: printf(" %u %u", m->u.ack.acked_type, m->u.ack.acked_seq); break;
    case HP_ERROR:
        printf(" %u %u %u %ld", m->u.error.code, m->u.error.ref_type, m->u.error.ref_seq, (long)m->u.error.detail);
        break;
    default: break;
    }
    printf("\n");
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

int main(void)
{
    static hp_decoder_t dec;
    hp_msg_t m;
    int c;
    hp_decoder_init(&dec, HP_PROTOCOL_VERSION);
    while ((c = getchar()) != EOF) {
        if (c == 'E') {
            encode_line();
        } else if (c == 'D') {
            int hi = -1, v;
            while ((c = getchar()) != EOF && c != '\n') {
                if ((v = hexval(c)) < 0) continue;
                if (hi < 0) { hi = v; continue; }
                if (hp_decoder_feed(&dec, (uint8_t)(hi * 16 + v), &m)) print_msg(&m);
                hi = -1;
            }
            printf(".\n");
        } else if (c == 'S') {
            printf("S %lu %lu %lu %lu %lu %lu %lu %u %u %u\n", (unsigned long)dec.stats.frames_ok,
                   (unsigned long)dec.stats.rej_length, (unsigned long)dec.stats.rej_cobs,
                   (unsigned long)dec.stats.rej_crc, (unsigned long)dec.stats.rej_version,
                   (unsigned long)dec.stats.rej_type, (unsigned long)dec.stats.bytes_discarded,
                   dec.last_foreign_version, dec.last_foreign_type, dec.last_foreign_seq);
        } else {
            continue;
        }
        fflush(stdout);
    }
    return 0;
}
