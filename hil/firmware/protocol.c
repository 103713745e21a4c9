/* See protocol.h. */
#include "protocol.h"

#include <string.h>

/* Byte-wise table, in flash on the AVR (1 KiB of its 256 KiB; RAM is 8 KiB). Measured in simavr
 * at 16 MHz: a nibble table in RAM took 125 cycles per byte, because each 32-bit shift by 4 is
 * four multi-byte shifts on an 8-bit core; the byte table's shift by 8 is byte moves. */
#ifdef __AVR__
#include <avr/pgmspace.h>
#define HP_CRC_TABLE_ATTR PROGMEM
#define HP_CRC_TABLE_READ(i) pgm_read_dword(&crc_table[(i)])
#else
#define HP_CRC_TABLE_ATTR
#define HP_CRC_TABLE_READ(i) (crc_table[(i)])
#endif

static const uint32_t crc_table[256] HP_CRC_TABLE_ATTR = {
    0x00000000UL, 0x77073096UL, 0xEE0E612CUL, 0x990951BAUL, 0x076DC419UL, 0x706AF48FUL,
    0xE963A535UL, 0x9E6495A3UL, 0x0EDB8832UL, 0x79DCB8A4UL, 0xE0D5E91EUL, 0x97D2D988UL,
    0x09B64C2BUL, 0x7EB17CBDUL, 0xE7B82D07UL, 0x90BF1D91UL, 0x1DB71064UL, 0x6AB020F2UL,
    0xF3B97148UL, 0x84BE41DEUL, 0x1ADAD47DUL, 0x6DDDE4EBUL, 0xF4D4B551UL, 0x83D385C7UL,
    0x136C9856UL, 0x646BA8C0UL, 0xFD62F97AUL, 0x8A65C9ECUL, 0x14015C4FUL, 0x63066CD9UL,
    0xFA0F3D63UL, 0x8D080DF5UL, 0x3B6E20C8UL, 0x4C69105EUL, 0xD56041E4UL, 0xA2677172UL,
    0x3C03E4D1UL, 0x4B04D447UL, 0xD20D85FDUL, 0xA50AB56BUL, 0x35B5A8FAUL, 0x42B2986CUL,
    0xDBBBC9D6UL, 0xACBCF940UL, 0x32D86CE3UL, 0x45DF5C75UL, 0xDCD60DCFUL, 0xABD13D59UL,
    0x26D930ACUL, 0x51DE003AUL, 0xC8D75180UL, 0xBFD06116UL, 0x21B4F4B5UL, 0x56B3C423UL,
    0xCFBA9599UL, 0xB8BDA50FUL, 0x2802B89EUL, 0x5F058808UL, 0xC60CD9B2UL, 0xB10BE924UL,
    0x2F6F7C87UL, 0x58684C11UL, 0xC1611DABUL, 0xB6662D3DUL, 0x76DC4190UL, 0x01DB7106UL,
    0x98D220BCUL, 0xEFD5102AUL, 0x71B18589UL, 0x06B6B51FUL, 0x9FBFE4A5UL, 0xE8B8D433UL,
    0x7807C9A2UL, 0x0F00F934UL, 0x9609A88EUL, 0xE10E9818UL, 0x7F6A0DBBUL, 0x086D3D2DUL,
    0x91646C97UL, 0xE6635C01UL, 0x6B6B51F4UL, 0x1C6C6162UL, 0x856530D8UL, 0xF262004EUL,
    0x6C0695EDUL, 0x1B01A57BUL, 0x8208F4C1UL, 0xF50FC457UL, 0x65B0D9C6UL, 0x12B7E950UL,
    0x8BBEB8EAUL, 0xFCB9887CUL, 0x62DD1DDFUL, 0x15DA2D49UL, 0x8CD37CF3UL, 0xFBD44C65UL,
    0x4DB26158UL, 0x3AB551CEUL, 0xA3BC0074UL, 0xD4BB30E2UL, 0x4ADFA541UL, 0x3DD895D7UL,
    0xA4D1C46DUL, 0xD3D6F4FBUL, 0x4369E96AUL, 0x346ED9FCUL, 0xAD678846UL, 0xDA60B8D0UL,
    0x44042D73UL, 0x33031DE5UL, 0xAA0A4C5FUL, 0xDD0D7CC9UL, 0x5005713CUL, 0x270241AAUL,
    0xBE0B1010UL, 0xC90C2086UL, 0x5768B525UL, 0x206F85B3UL, 0xB966D409UL, 0xCE61E49FUL,
    0x5EDEF90EUL, 0x29D9C998UL, 0xB0D09822UL, 0xC7D7A8B4UL, 0x59B33D17UL, 0x2EB40D81UL,
    0xB7BD5C3BUL, 0xC0BA6CADUL, 0xEDB88320UL, 0x9ABFB3B6UL, 0x03B6E20CUL, 0x74B1D29AUL,
    0xEAD54739UL, 0x9DD277AFUL, 0x04DB2615UL, 0x73DC1683UL, 0xE3630B12UL, 0x94643B84UL,
    0x0D6D6A3EUL, 0x7A6A5AA8UL, 0xE40ECF0BUL, 0x9309FF9DUL, 0x0A00AE27UL, 0x7D079EB1UL,
    0xF00F9344UL, 0x8708A3D2UL, 0x1E01F268UL, 0x6906C2FEUL, 0xF762575DUL, 0x806567CBUL,
    0x196C3671UL, 0x6E6B06E7UL, 0xFED41B76UL, 0x89D32BE0UL, 0x10DA7A5AUL, 0x67DD4ACCUL,
    0xF9B9DF6FUL, 0x8EBEEFF9UL, 0x17B7BE43UL, 0x60B08ED5UL, 0xD6D6A3E8UL, 0xA1D1937EUL,
    0x38D8C2C4UL, 0x4FDFF252UL, 0xD1BB67F1UL, 0xA6BC5767UL, 0x3FB506DDUL, 0x48B2364BUL,
    0xD80D2BDAUL, 0xAF0A1B4CUL, 0x36034AF6UL, 0x41047A60UL, 0xDF60EFC3UL, 0xA867DF55UL,
    0x316E8EEFUL, 0x4669BE79UL, 0xCB61B38CUL, 0xBC66831AUL, 0x256FD2A0UL, 0x5268E236UL,
    0xCC0C7795UL, 0xBB0B4703UL, 0x220216B9UL, 0x5505262FUL, 0xC5BA3BBEUL, 0xB2BD0B28UL,
    0x2BB45A92UL, 0x5CB36A04UL, 0xC2D7FFA7UL, 0xB5D0CF31UL, 0x2CD99E8BUL, 0x5BDEAE1DUL,
    0x9B64C2B0UL, 0xEC63F226UL, 0x756AA39CUL, 0x026D930AUL, 0x9C0906A9UL, 0xEB0E363FUL,
    0x72076785UL, 0x05005713UL, 0x95BF4A82UL, 0xE2B87A14UL, 0x7BB12BAEUL, 0x0CB61B38UL,
    0x92D28E9BUL, 0xE5D5BE0DUL, 0x7CDCEFB7UL, 0x0BDBDF21UL, 0x86D3D2D4UL, 0xF1D4E242UL,
    0x68DDB3F8UL, 0x1FDA836EUL, 0x81BE16CDUL, 0xF6B9265BUL, 0x6FB077E1UL, 0x18B74777UL,
    0x88085AE6UL, 0xFF0F6A70UL, 0x66063BCAUL, 0x11010B5CUL, 0x8F659EFFUL, 0xF862AE69UL,
    0x616BFFD3UL, 0x166CCF45UL, 0xA00AE278UL, 0xD70DD2EEUL, 0x4E048354UL, 0x3903B3C2UL,
    0xA7672661UL, 0xD06016F7UL, 0x4969474DUL, 0x3E6E77DBUL, 0xAED16A4AUL, 0xD9D65ADCUL,
    0x40DF0B66UL, 0x37D83BF0UL, 0xA9BCAE53UL, 0xDEBB9EC5UL, 0x47B2CF7FUL, 0x30B5FFE9UL,
    0xBDBDF21CUL, 0xCABAC28AUL, 0x53B39330UL, 0x24B4A3A6UL, 0xBAD03605UL, 0xCDD70693UL,
    0x54DE5729UL, 0x23D967BFUL, 0xB3667A2EUL, 0xC4614AB8UL, 0x5D681B02UL, 0x2A6F2B94UL,
    0xB40BBE37UL, 0xC30C8EA1UL, 0x5A05DF1BUL, 0x2D02EF8DUL};

uint32_t hp_crc32(const uint8_t *data, size_t n)
{
    uint32_t crc = 0xFFFFFFFFUL;
    size_t i;
    for (i = 0; i < n; ++i) crc = HP_CRC_TABLE_READ((uint8_t)(crc ^ data[i])) ^ (crc >> 8);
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
    case HP_INFO: return 33;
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
        p = put32(p, x->boot_id); p = put8(p, x->ref_type); p = put16(p, x->ref_seq);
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
        x->boot_id = get32(p + 26); x->ref_type = p[30]; x->ref_seq = get16(p + 31);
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

/* Not inlined into hp_decoder_feed: its 43-byte stack frame would then be set up for every byte
 * received (measured in simavr: 145 instead of ~30 cycles per byte on the AVR). */
#if defined(__GNUC__)
#define HP_NOINLINE __attribute__((noinline))
#else
#define HP_NOINLINE
#endif

static HP_NOINLINE int finish(hp_decoder_t *d, hp_msg_t *out)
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
        d->last_foreign_type = body[1];
        d->last_foreign_seq = get16(body + 2);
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
