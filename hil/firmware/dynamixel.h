/* Dynamixel Protocol 1.0 (RX-24F and the AX/RX/MX-in-1.0 family) as a plain C99 module: instruction
 * packets out, status packets in. No I/O and no clock: the firmware's glue owns the UART and the
 * direction pin, so the host tests compile this file and check it byte for byte.
 *
 * Packet: FF FF ID LEN INST PARAM... CHK, LEN = number of params + 2,
 *         CHK = ~(ID + LEN + INST + sum(PARAM)) & 0xFF.
 * Status: FF FF ID LEN ERR PARAM... CHK (the same shape, ERR in place of INST). */
#ifndef DYNAMIXEL_H
#define DYNAMIXEL_H

#include <stddef.h>
#include <stdint.h>

#define DXL_BROADCAST_ID 0xFEu
#define DXL_MAX_PARAMS 16u /* the largest status this firmware asks for is 6 bytes of data */
#define DXL_MAX_PACKET (6u + DXL_MAX_PARAMS)

enum dxl_instruction {
    DXL_PING = 0x01,
    DXL_READ = 0x02,
    DXL_WRITE = 0x03,
    DXL_REG_WRITE = 0x04,
    DXL_ACTION = 0x05,
    DXL_RESET = 0x06,
    DXL_SYNC_WRITE = 0x83
};

/* Control table addresses (RX-24F e-manual); the ones this firmware uses and the emulator holds. */
enum dxl_register {
    DXL_MODEL_NUMBER = 0,      /* 2 bytes, RX-24F = 24 */
    DXL_FIRMWARE_VERSION = 2,
    DXL_ID = 3,
    DXL_BAUD_RATE = 4,         /* 2000000 / (value + 1) bps: 3 = 500 kbps */
    DXL_RETURN_DELAY = 5,      /* 2 us per unit */
    DXL_CW_ANGLE_LIMIT = 6,    /* 2 bytes */
    DXL_CCW_ANGLE_LIMIT = 8,   /* 2 bytes */
    DXL_STATUS_RETURN_LEVEL = 16,
    DXL_ALARM_SHUTDOWN = 18,
    DXL_TORQUE_ENABLE = 24,
    DXL_LED = 25,
    DXL_GOAL_POSITION = 30,    /* 2 bytes */
    DXL_MOVING_SPEED = 32,     /* 2 bytes, 0 = as fast as possible */
    DXL_TORQUE_LIMIT = 34,     /* 2 bytes, 1023 = max */
    DXL_PRESENT_POSITION = 36, /* 2 bytes */
    DXL_PRESENT_SPEED = 38,    /* 2 bytes, bit 10 = CW */
    DXL_PRESENT_LOAD = 40,     /* 2 bytes, bit 10 = CW */
    DXL_PRESENT_VOLTAGE = 42,
    DXL_PRESENT_TEMPERATURE = 43,
    DXL_MOVING = 46,
    DXL_TABLE_SIZE = 50
};

/* Status packet error bits. */
enum dxl_error_bit {
    DXL_ERR_VOLTAGE = 1u << 0,
    DXL_ERR_ANGLE_LIMIT = 1u << 1,
    DXL_ERR_OVERHEATING = 1u << 2,
    DXL_ERR_RANGE = 1u << 3,
    DXL_ERR_CHECKSUM = 1u << 4,
    DXL_ERR_OVERLOAD = 1u << 5,
    DXL_ERR_INSTRUCTION = 1u << 6
};

/* ~(ID + LEN + INST/ERR + params) over the bytes after FF FF, excluding the checksum itself. */
uint8_t dxl_checksum(const uint8_t *id_to_last_param, size_t n);

/* An instruction packet into out (capacity >= 6 + n_params); returns its length, 0 if too long. */
size_t dxl_packet(uint8_t *out, size_t cap, uint8_t id, uint8_t instruction, const uint8_t *params, uint8_t n_params);
size_t dxl_write_u8(uint8_t *out, size_t cap, uint8_t id, uint8_t address, uint8_t value);
size_t dxl_write_u16(uint8_t *out, size_t cap, uint8_t id, uint8_t address, uint16_t value);
size_t dxl_read(uint8_t *out, size_t cap, uint8_t id, uint8_t address, uint8_t length);
size_t dxl_ping(uint8_t *out, size_t cap, uint8_t id);

/* A signed value of a Present Speed / Present Load register: bits 0-9 magnitude, bit 10 set = CW
 * (negative: position counts decrease). */
int16_t dxl_signed10(uint16_t raw);

/* Incremental status packet parser: resynchronizes on FF FF, checks LEN and the checksum. */
typedef struct {
    uint8_t state;
    uint8_t id, len, error, n;
    uint8_t params[DXL_MAX_PARAMS];
    uint8_t sum;
    uint16_t discarded; /* bytes thrown away while hunting for FF FF (echo, noise) */
} dxl_parser_t;

enum dxl_feed_result { DXL_MORE = 0, DXL_STATUS = 1, DXL_BAD_CHECKSUM = -1, DXL_BAD_LENGTH = -2 };

void dxl_parser_reset(dxl_parser_t *p);
/* One received byte; DXL_STATUS when a whole, checksum-valid status packet ended with it. */
int dxl_parser_feed(dxl_parser_t *p, uint8_t byte);
/* Little-endian 16-bit value at params[i] of the last status. */
uint16_t dxl_param_u16(const dxl_parser_t *p, uint8_t i);

/* The bits of one transaction's outcome, as the telemetry reports them. */
typedef enum { DXL_OK = 0, DXL_TIMEOUT = 1, DXL_CORRUPT = 2, DXL_WRONG_ID = 3, DXL_SHORT = 4 } dxl_result_t;

/* Checks a parsed status against what was asked: the id and the expected number of params. */
dxl_result_t dxl_check_status(const dxl_parser_t *p, uint8_t id, uint8_t n_params);

#endif
