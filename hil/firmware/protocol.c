/* See protocol.h. */
#include "protocol.h"

#include <string.h>

/* Nibble table: 64 bytes instead of 1 KiB, two lookups per byte (RAM on the AVR is 8 KiB). */
static const uint32_t crc_nibble[16] = {
    0x00000000UL, 0x1DB71064UL, 0x3B6E20C8UL, 0x26D930ACUL, 0x76DC4190UL, 0x6B6B51F4UL,
    0x4DB26158UL, 0x5005713CUL, 0xEDB88320UL, 0xF00F9344UL, 0xD6D6A3E8UL, 0xCB61B38CUL,
    0x9B64C2B0UL, 0x86D3D2D4UL, 0xA00AE278UL, 0xBDBDF21CUL};

uint32_t hp_crc32(const uint8_t *data, size_t n)
{
    uint32_t crc = 0xFFFFFFFFUL;
    size_t i;
    for (i = 0; i < n; ++i) {
        crc = crc_nibble[(crc ^ data[i]) & 0x0Fu] ^ (crc >> 4);
        crc = crc_nibble[(crc ^ (uint32_t)(data[i] >> 4)) & 0x0Fu] ^ (crc >> 4);
    }
    return crc ^ 0xFFFFFFFFUL;
}

size_t hp_cobs_encode(const uint8_t *src, size_t n, uint8_t *dst)
{
    size_t code_at = 0, out = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; ++i) {
        if (src[i] == 0) {
            dst[code_at] = code;
            code_at = out++;
            code = 1;
        } else {
            dst[out++] = src[i];
            if (++code == 0xFF) {
                dst[code_at] = code;
                code_at = out++;
                code = 1;
            }
        }
    }
    dst[code_at] = code;
    return out;
}

int hp_cobs_decode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap)
{
    size_t i = 0, out = 0;
    if (n == 0) return 0;
    for (;;) {
        uint8_t code = src[i++];
        size_t end = i + code - 1u, k;
        if (code == 0 || end > n) return -1;
        for (k = i; k < end; ++k) {
            if (src[k] == 0 || out >= cap) return -1;
            dst[out++] = src[k];
        }
        i = end;
        if (i == n) break;
        if (code < 0xFF) {
            if (out >= cap) return -1;
            dst[out++] = 0;
        }
    }
    return (int)out;
}

int hp_payload_size(uint8_t type)
{
    switch (type) {
    case HP_HELLO: return 0;
    case HP_INFO: return 30;
    case HP_TELEMETRY: return 23;
    case HP_SETPOINT: return 6;
    case HP_MODE: return 1;
    case HP_ACK: return 3;
    case HP_ERROR: return 8;
    default: return -1;
    }
}

/* ---- little-endian packing */
static uint8_t *put8(uint8_t *p, uint8_t v) { *p++ = v; return p; }
static uint8_t *put16(uint8_t *p, uint16_t v) { *p++ = (uint8_t)v; *p++ = (uint8_t)(v >> 8); return p; }
static uint8_t *put32(uint8_t *p, uint32_t v)
{
    *p++ = (uint8_t)v; *p++ = (uint8_t)(v >> 8); *p++ = (uint8_t)(v >> 16); *p++ = (uint8_t)(v >> 24);
    return p;
}
static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint8_t *put_payload(const hp_msg_t *m, uint8_t *p)
{
    switch (m->type) {
    case HP_INFO: {
        const hp_info_t *x = &m->u.info;
        p = put8(p, x->fw_major); p = put8(p, x->fw_minor); p = put8(p, x->fw_patch);
        p = put32(p, x->encoder_cpr);
        p = put16(p, x->servo_model); p = put16(p, x->servo_center); p = put16(p, x->servo_min);
        p = put16(p, x->servo_max); p = put16(p, x->servo_max_count); p = put16(p, x->servo_range_cdeg);
        p = put32(p, x->tick_us); p = put8(p, x->watchdog_ticks); p = put16(p, x->torque_off_ms);
        p = put32(p, x->boot_id);
        break;
    }
    case HP_TELEMETRY: {
        const hp_telemetry_t *x = &m->u.telemetry;
        p = put32(p, x->tick); p = put32(p, (uint32_t)x->encoder);
        p = put16(p, x->servo_position); p = put16(p, (uint16_t)x->servo_speed);
        p = put16(p, (uint16_t)x->servo_load); p = put16(p, x->goal_position);
        p = put16(p, x->status); p = put8(p, x->servo_error);
        p = put16(p, x->last_cmd_seq); p = put16(p, x->last_cmd_age_us);
        break;
    }
    case HP_SETPOINT:
        p = put16(p, m->u.setpoint.goal_position); p = put32(p, m->u.setpoint.answers_tick);
        break;
    case HP_MODE: p = put8(p, m->u.mode.mode); break;
    case HP_ACK: p = put8(p, m->u.ack.acked_type); p = put16(p, m->u.ack.acked_seq); break;
    case HP_ERROR:
        p = put8(p, m->u.error.code); p = put8(p, m->u.error.ref_type);
        p = put16(p, m->u.error.ref_seq); p = put32(p, (uint32_t)m->u.error.detail);
        break;
    default: break; /* HELLO: no payload */
    }
    return p;
}

static void get_payload(hp_msg_t *m, const uint8_t *p)
{
    switch (m->type) {
    case HP_INFO: {
        hp_info_t *x = &m->u.info;
        x->fw_major = p[0]; x->fw_minor = p[1]; x->fw_patch = p[2];
        x->encoder_cpr = get32(p + 3);
        x->servo_model = get16(p + 7); x->servo_center = get16(p + 9); x->servo_min = get16(p + 11);
        x->servo_max = get16(p + 13); x->servo_max_count = get16(p + 15); x->servo_range_cdeg = get16(p + 17);
        x->tick_us = get32(p + 19); x->watchdog_ticks = p[23]; x->torque_off_ms = get16(p + 24);
        x->boot_id = get32(p + 26);
        break;
    }
    case HP_TELEMETRY: {
        hp_telemetry_t *x = &m->u.telemetry;
        x->tick = get32(p); x->encoder = (int32_t)get32(p + 4);
        x->servo_position = get16(p + 8); x->servo_speed = (int16_t)get16(p + 10);
        x->servo_load = (int16_t)get16(p + 12); x->goal_position = get16(p + 14);
        x->status = get16(p + 16); x->servo_error = p[18];
        x->last_cmd_seq = get16(p + 19); x->last_cmd_age_us = get16(p + 21);
        break;
    }
    case HP_SETPOINT: m->u.setpoint.goal_position = get16(p); m->u.setpoint.answers_tick = get32(p + 2); break;
    case HP_MODE: m->u.mode.mode = p[0]; break;
    case HP_ACK: m->u.ack.acked_type = p[0]; m->u.ack.acked_seq = get16(p + 1); break;
    case HP_ERROR:
        m->u.error.code = p[0]; m->u.error.ref_type = p[1];
        m->u.error.ref_seq = get16(p + 2); m->u.error.detail = (int32_t)get32(p + 4);
        break;
    default: break;
    }
}

size_t hp_encode(const hp_msg_t *m, uint8_t *out, size_t cap)
{
    uint8_t body[HP_MAX_FRAME];
    uint8_t *p = body;
    uint32_t crc;
    size_t n;
    int size = hp_payload_size(m->type);
    if (size < 0 || cap < HP_MAX_WIRE) return 0;
    p = put8(p, m->version); p = put8(p, m->type); p = put16(p, m->seq); p = put32(p, m->timestamp_us);
    p = put_payload(m, p);
    crc = hp_crc32(body, (size_t)(p - body));
    p = put32(p, crc);
    out[0] = 0; /* ends any garbage before this frame (see docs/hil-protocol.md) */
    n = 1 + hp_cobs_encode(body, (size_t)(p - body), out + 1);
    out[n++] = 0;
    return n;
}

void hp_decoder_init(hp_decoder_t *d, uint8_t version)
{
    memset(d, 0, sizeof *d);
    d->version = version;
}

static int finish(hp_decoder_t *d, hp_msg_t *out)
{
    uint8_t body[HP_MAX_ENCODED];
    uint8_t n = d->len;
    int len, size;
    d->len = 0;
    if (d->overflow) {
        d->overflow = 0;
        d->stats.rej_length++;
        return 0;
    }
    len = hp_cobs_decode(d->buf, n, body, sizeof body);
    if (len < 0) { d->stats.rej_cobs++; d->stats.bytes_discarded += n; return 0; }
    if (len < (int)(HP_HEADER_SIZE + HP_CRC_SIZE)) { d->stats.rej_length++; d->stats.bytes_discarded += n; return 0; }
    if (hp_crc32(body, (size_t)len - HP_CRC_SIZE) != get32(body + len - HP_CRC_SIZE)) {
        d->stats.rej_crc++; d->stats.bytes_discarded += n; return 0;
    }
    if (body[0] != d->version) {
        d->last_foreign_version = body[0];
        d->stats.rej_version++; d->stats.bytes_discarded += n; return 0;
    }
    size = hp_payload_size(body[1]);
    if (size < 0) { d->stats.rej_type++; d->stats.bytes_discarded += n; return 0; }
    if (len != (int)(HP_HEADER_SIZE + HP_CRC_SIZE) + size) { d->stats.rej_length++; d->stats.bytes_discarded += n; return 0; }
    out->version = body[0];
    out->type = body[1];
    out->seq = get16(body + 2);
    out->timestamp_us = get32(body + 4);
    get_payload(out, body + HP_HEADER_SIZE);
    d->stats.frames_ok++;
    return 1;
}

int hp_decoder_feed(hp_decoder_t *d, uint8_t byte, hp_msg_t *out)
{
    if (byte == 0) {
        if (d->len == 0 && !d->overflow) return 0; /* idle delimiter */
        return finish(d, out);
    }
    if (d->overflow) {
        d->stats.bytes_discarded++;
    } else if (d->len < HP_MAX_ENCODED) {
        d->buf[d->len++] = byte;
    } else {
        d->stats.bytes_discarded += (uint32_t)d->len + 1u;
        d->len = 0;
        d->overflow = 1;
    }
    return 0;
}
