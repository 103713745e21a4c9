/* The HIL wire protocol (docs/hil-protocol.md) as a plain C99 module: frame encode and an
 * incremental decoder. No malloc, fixed buffers, no I/O; builds for the ATmega2560 and for the
 * host, where the tests cross-check it against hil/protocol (Python) on shared vectors and
 * fuzzed streams. Layouts are little-endian and packed by hand (no struct punning), so the
 * module is independent of the compiler's padding and the CPU's byte order. */
#ifndef HIL_PROTOCOL_H
#define HIL_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#ifndef HP_PROTOCOL_VERSION /* -DHP_PROTOCOL_VERSION=2u builds a mismatch-test firmware (hil.emulator protocol_version) */
#define HP_PROTOCOL_VERSION 2u
#endif
#define HP_HEADER_SIZE 8u
#define HP_CRC_SIZE 4u
#define HP_MAX_FRAME 45u               /* INFO, the largest frame (header + payload + CRC) */
#define HP_MAX_ENCODED (HP_MAX_FRAME + 1u) /* COBS adds one byte (frames < 254 bytes) */
#define HP_MAX_WIRE (HP_MAX_ENCODED + 2u)  /* plus a 0x00 delimiter before and after */

enum hp_type {
    HP_HELLO = 0x01,
    HP_INFO = 0x02,
    HP_TELEMETRY = 0x10,
    HP_SETPOINT = 0x20,
    HP_MODE = 0x30,
    HP_ACK = 0x40,
    HP_ERROR = 0x41
};

enum hp_mode { HP_MODE_ARM = 1, HP_MODE_SAFE = 2, HP_MODE_TORQUE_OFF = 3, HP_MODE_SET_ENCODER_ZERO = 4 };

enum hp_status {
    HP_ST_WATCHDOG = 1u << 0,
    HP_ST_TORQUE_ENABLED = 1u << 1,
    HP_ST_ARMED = 1u << 2,
    HP_ST_SAFE = 1u << 3,
    HP_ST_SPEED_VALID = 1u << 4,
    HP_ST_LOAD_VALID = 1u << 5,
    HP_ST_SERVO_TIMEOUT = 1u << 6,
    HP_ST_SERVO_RANGE = 1u << 7,
    HP_ST_GOAL_CLAMPED = 1u << 8,
    HP_ST_ENCODER_ZEROED = 1u << 9
};

enum hp_error_code {
    HP_ERR_VERSION_MISMATCH = 1,
    HP_ERR_NOT_ARMED = 2,
    HP_ERR_BAD_STATE = 3,
    HP_ERR_BAD_ARGUMENT = 4,
    HP_ERR_SERVO_FAULT = 5
};

typedef struct {
    uint8_t fw_major, fw_minor, fw_patch;
    uint32_t encoder_cpr;
    uint16_t servo_model, servo_center, servo_min, servo_max, servo_max_count, servo_range_cdeg;
    uint32_t tick_us;
    uint8_t watchdog_ticks;
    uint16_t torque_off_ms;
    uint32_t boot_id;
    uint8_t ref_type;  /* HP_HELLO when answering one, 0 when unsolicited (boot) */
    uint16_t ref_seq;  /* that HELLO's seq */
} hp_info_t;

typedef struct {
    uint32_t tick;
    int32_t encoder;
    uint16_t servo_position;
    int16_t servo_speed, servo_load;
    uint16_t goal_position, status;
    uint8_t servo_error;
    uint16_t last_cmd_seq, last_cmd_age_us;
} hp_telemetry_t;

typedef struct { uint16_t goal_position; uint32_t answers_tick; } hp_setpoint_t;
typedef struct { uint8_t mode; } hp_mode_t;
typedef struct { uint8_t acked_type; uint16_t acked_seq; } hp_ack_t;
typedef struct { uint8_t code, ref_type; uint16_t ref_seq; int32_t detail; } hp_error_t;

typedef struct {
    uint8_t version; /* HP_PROTOCOL_VERSION unless testing a mismatch */
    uint8_t type;    /* enum hp_type */
    uint16_t seq;
    uint32_t timestamp_us;
    union {
        hp_info_t info;
        hp_telemetry_t telemetry;
        hp_setpoint_t setpoint;
        hp_mode_t mode;
        hp_ack_t ack;
        hp_error_t error;
    } u;
} hp_msg_t;

/* Reject counters, the same reasons in the same order of checks as hil.protocol.Decoder. */
typedef struct {
    uint32_t frames_ok;
    uint32_t rej_length, rej_cobs, rej_crc, rej_version, rej_type;
    uint32_t bytes_discarded;
} hp_stats_t;

typedef struct {
    uint8_t buf[HP_MAX_ENCODED];
    uint8_t len;
    uint8_t overflow;
    uint8_t version;              /* the version this side speaks */
    uint8_t last_foreign_version; /* of the last CRC-valid frame of another version, 0 if none */
    uint8_t last_foreign_type;    /* that frame's bytes 1 and 2-3, read as this version's header */
    uint16_t last_foreign_seq;    /* (type and seq), for ERROR VERSION_MISMATCH's ref_type / ref_seq */
    hp_stats_t stats;
} hp_decoder_t;

/* CRC-32 (ISO-HDLC, as zlib): reflected 0x04C11DB7, init and xorout 0xFFFFFFFF. */
uint32_t hp_crc32(const uint8_t *data, size_t n);

/* COBS: encode n < 254 bytes into dst (n + 1 bytes, no delimiter); returns the length. */
size_t hp_cobs_encode(const uint8_t *src, size_t n, uint8_t *dst);
/* COBS decode n bytes (no delimiter) into dst of capacity cap; returns the length or -1. */
int hp_cobs_decode(const uint8_t *src, size_t n, uint8_t *dst, size_t cap);

/* Payload size of a message type, or -1 for an unknown type. */
int hp_payload_size(uint8_t type);

/* The wire bytes of m (0x00, COBS frame, 0x00) into out; returns their count, 0 on an unknown type
 * or if cap < HP_MAX_WIRE would not hold them. */
size_t hp_encode(const hp_msg_t *m, uint8_t *out, size_t cap);

void hp_decoder_init(hp_decoder_t *d, uint8_t version);
/* Feed one received byte; returns 1 when it completed a valid frame (then *out holds it), else 0. */
int hp_decoder_feed(hp_decoder_t *d, uint8_t byte, hp_msg_t *out);

#endif
