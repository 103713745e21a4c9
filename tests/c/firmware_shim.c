/* The firmware's plain C modules (device.c, dynamixel.c, protocol.c) behind a flat ABI for ctypes:
 * frames go in and out as wire bytes, so the tests read every reply with the Python decoder (an
 * independent implementation) and drive the state machine with the device's clock in hand. */
#include <stdlib.h>
#include <string.h>

#include "device.h"
#include "dynamixel.h"
#include "protocol.h"

typedef struct {
    dev_t dev;
    hp_decoder_t dec;
} shim_t;

void *shim_new(uint32_t boot_id, uint32_t now_us, uint8_t watchdog_ticks, uint16_t torque_off_ms)
{
    shim_t *s = calloc(1, sizeof *s);
    dev_config_t cfg = {2000, 5, 1000, 4096, HP_PROTOCOL_VERSION};
    cfg.watchdog_ticks = watchdog_ticks;
    cfg.torque_off_ms = torque_off_ms;
    dev_init(&s->dev, &cfg, boot_id, now_us);
    hp_decoder_init(&s->dec, HP_PROTOCOL_VERSION);
    return s;
}

void shim_free(void *s) { free(s); }

static size_t put(const hp_msg_t *m, uint8_t *out, size_t cap, size_t at)
{
    return at + hp_encode(m, out + at, cap - at);
}

/* Host bytes in, as the firmware's receive loop handles them; the replies' wire bytes out. */
size_t shim_feed(void *p, const uint8_t *wire, size_t n, uint32_t now_us, int32_t raw, uint8_t *out, size_t cap)
{
    shim_t *s = p;
    size_t i, at = 0;
    for (i = 0; i < n; ++i) {
        hp_msg_t in, reply;
        uint32_t vrej = s->dec.stats.rej_version;
        if (hp_decoder_feed(&s->dec, wire[i], &in)) {
            if (dev_handle(&s->dev, &in, now_us, raw, &reply)) at = put(&reply, out, cap, at);
        } else if (s->dec.stats.rej_version != vrej) {
            dev_version_mismatch(&s->dev, now_us, s->dec.last_foreign_type, s->dec.last_foreign_seq, &reply);
            at = put(&reply, out, cap, at);
        }
    }
    return at;
}

/* One tick: watchdog, then telemetry with this servo reading. */
size_t shim_tick(void *p, uint32_t now_us, int32_t raw, uint8_t answered, uint16_t position, int16_t speed, int16_t load, uint8_t error, uint8_t *out, size_t cap)
{
    shim_t *s = p;
    hp_msg_t m;
    dev_servo_t sv;
    sv.answered = answered;
    sv.position = position;
    sv.speed = speed;
    sv.load = load;
    sv.error = error;
    dev_check_watchdog(&s->dev, now_us);
    dev_telemetry(&s->dev, now_us, raw, &sv, &m);
    return put(&m, out, cap, 0);
}

size_t shim_info(void *p, uint32_t now_us, uint8_t *out, size_t cap)
{
    shim_t *s = p;
    hp_msg_t m;
    dev_info(&s->dev, now_us, 0, &m);
    return put(&m, out, cap, 0);
}

/* The servo writes the glue would make now (DEV_DIRTY_* bits), cleared as the glue does. */
uint8_t shim_take_dirty(void *p)
{
    shim_t *s = p;
    uint8_t d = s->dev.servo_dirty;
    s->dev.servo_dirty = 0;
    return d;
}

uint16_t shim_goal(void *p) { return ((shim_t *)p)->dev.goal; }
uint8_t shim_torque(void *p) { return ((shim_t *)p)->dev.torque_on; }
uint32_t shim_rejected(void *p)
{
    const hp_stats_t *st = &((shim_t *)p)->dec.stats;
    return st->rej_length + st->rej_cobs + st->rej_crc + st->rej_version + st->rej_type;
}

/* Status packets parsed from a byte stream: for each one, id, error, n and the params go to out
 * (4 + n bytes); negative results (bad checksum/length) are recorded as id 0xFF error 0xFF n 0
 * followed by the result code + 128. Returns the bytes written. */
size_t shim_dxl_parse(const uint8_t *bytes, size_t n, uint8_t *out, size_t cap)
{
    dxl_parser_t p;
    size_t i, at = 0;
    dxl_parser_reset(&p);
    for (i = 0; i < n; ++i) {
        int r = dxl_parser_feed(&p, bytes[i]);
        if (r == DXL_STATUS && at + 3u + p.n <= cap) {
            out[at++] = p.id;
            out[at++] = p.error;
            out[at++] = p.n;
            memcpy(out + at, p.params, p.n);
            at += p.n;
        } else if (r < 0 && at + 4u <= cap) {
            out[at++] = 0xFF;
            out[at++] = 0xFF;
            out[at++] = 1;
            out[at++] = (uint8_t)(r + 128);
        }
    }
    return at;
}
