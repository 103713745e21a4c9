/* See dynamixel.h. */
#include "dynamixel.h"

uint8_t dxl_checksum(const uint8_t *p, size_t n)
{
    uint8_t sum = 0;
    size_t i;
    for (i = 0; i < n; ++i) sum = (uint8_t)(sum + p[i]);
    return (uint8_t)~sum;
}

size_t dxl_packet(uint8_t *out, size_t cap, uint8_t id, uint8_t instruction, const uint8_t *params, uint8_t n_params)
{
    size_t n = 6u + n_params, i;
    if (n > cap || n_params > 253u - 2u) return 0;
    out[0] = 0xFF;
    out[1] = 0xFF;
    out[2] = id;
    out[3] = (uint8_t)(n_params + 2u);
    out[4] = instruction;
    for (i = 0; i < n_params; ++i) out[5 + i] = params[i];
    out[n - 1] = dxl_checksum(out + 2, n - 3);
    return n;
}

size_t dxl_write_u8(uint8_t *out, size_t cap, uint8_t id, uint8_t address, uint8_t value)
{
    uint8_t p[2];
    p[0] = address;
    p[1] = value;
    return dxl_packet(out, cap, id, DXL_WRITE, p, 2);
}

size_t dxl_write_u16(uint8_t *out, size_t cap, uint8_t id, uint8_t address, uint16_t value)
{
    uint8_t p[3];
    p[0] = address;
    p[1] = (uint8_t)(value & 0xFFu);
    p[2] = (uint8_t)(value >> 8);
    return dxl_packet(out, cap, id, DXL_WRITE, p, 3);
}

size_t dxl_read(uint8_t *out, size_t cap, uint8_t id, uint8_t address, uint8_t length)
{
    uint8_t p[2];
    p[0] = address;
    p[1] = length;
    return dxl_packet(out, cap, id, DXL_READ, p, 2);
}

size_t dxl_ping(uint8_t *out, size_t cap, uint8_t id)
{
    return dxl_packet(out, cap, id, DXL_PING, 0, 0);
}

int16_t dxl_signed10(uint16_t raw)
{
    int16_t mag = (int16_t)(raw & 0x3FFu);
    return (raw & 0x400u) ? (int16_t)-mag : mag;
}

enum { S_FF1, S_FF2, S_ID, S_LEN, S_ERR, S_PARAM, S_CHK };

void dxl_parser_reset(dxl_parser_t *p)
{
    p->state = S_FF1;
    p->n = 0;
    p->discarded = 0;
}

int dxl_parser_feed(dxl_parser_t *p, uint8_t b)
{
    switch (p->state) {
    case S_FF1:
        if (b == 0xFF) p->state = S_FF2;
        else ++p->discarded;
        return DXL_MORE;
    case S_FF2:
        if (b == 0xFF) p->state = S_ID;
        else { p->state = S_FF1; p->discarded += 2; }
        return DXL_MORE;
    case S_ID:
        if (b == 0xFF) { ++p->discarded; return DXL_MORE; } /* FF FF FF: the id cannot be FF */
        p->id = b;
        p->sum = b;
        p->state = S_LEN;
        return DXL_MORE;
    case S_LEN:
        if (b < 2u || b > DXL_MAX_PARAMS + 2u) { p->state = S_FF1; return DXL_BAD_LENGTH; }
        p->len = b;
        p->sum = (uint8_t)(p->sum + b);
        p->state = S_ERR;
        return DXL_MORE;
    case S_ERR:
        p->error = b;
        p->sum = (uint8_t)(p->sum + b);
        p->n = 0;
        p->state = (p->len == 2u) ? S_CHK : S_PARAM;
        return DXL_MORE;
    case S_PARAM:
        p->params[p->n++] = b;
        p->sum = (uint8_t)(p->sum + b);
        if (p->n == (uint8_t)(p->len - 2u)) p->state = S_CHK;
        return DXL_MORE;
    default: /* S_CHK */
        p->state = S_FF1;
        p->sum = (uint8_t)~p->sum;
        return p->sum == b ? DXL_STATUS : DXL_BAD_CHECKSUM;
    }
}

uint16_t dxl_param_u16(const dxl_parser_t *p, uint8_t i)
{
    return (uint16_t)(p->params[i] | ((uint16_t)p->params[i + 1u] << 8));
}

dxl_result_t dxl_check_status(const dxl_parser_t *p, uint8_t id, uint8_t n_params)
{
    if (p->id != id) return DXL_WRONG_ID;
    if (p->n != n_params) return DXL_SHORT;
    return DXL_OK;
}
