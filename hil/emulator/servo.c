/* See servo.h. Register map and defaults: the RX-24F e-manual (Protocol 1.0 control table). */
#include "servo.h"

#include <string.h>

enum { ID = 3, BAUD = 4, RETURN_DELAY = 5, CW_LIMIT = 6, CCW_LIMIT = 8, STATUS_RETURN = 16, ALARM_SHUTDOWN = 18,
       TORQUE_ENABLE = 24, GOAL = 30, TORQUE_LIMIT = 34, PRESENT = 36, LOCK = 47 };
enum { E_ANGLE = 2, E_RANGE = 8, E_CHECKSUM = 16, E_INSTRUCTION = 64 };

static void put16(uint8_t *t, uint8_t a, uint16_t v)
{
    t[a] = (uint8_t)(v & 0xFF);
    t[a + 1] = (uint8_t)(v >> 8);
}

uint16_t emu_servo_u16(const emu_servo_t *s, uint8_t a) { return (uint16_t)(s->table[a] | (s->table[a + 1] << 8)); }

void emu_servo_init(emu_servo_t *s, uint8_t id, uint16_t cw_limit, uint16_t ccw_limit)
{
    uint8_t *t = s->table;
    memset(s, 0, sizeof *s);
    put16(t, 0, 24);  /* model RX-24F */
    t[2] = 0x1B;      /* firmware version */
    t[ID] = id;
    t[BAUD] = 3;      /* 2 Mbps / (3 + 1) = 500 kbps, as SUGAR runs it */
    t[RETURN_DELAY] = 250; /* factory default: 500 us */
    put16(t, CW_LIMIT, cw_limit);
    put16(t, CCW_LIMIT, ccw_limit);
    t[11] = 80;       /* temperature limit */
    t[12] = 60;       /* voltage limits 6.0 .. 24.0 V */
    t[13] = 240;
    put16(t, 14, 1023); /* max torque */
    t[STATUS_RETURN] = 2;
    t[17] = 36;       /* alarm LED: overheating | overload */
    t[ALARM_SHUTDOWN] = 36; /* overheating | overload turn the torque off */
    t[28] = 32;       /* compliance slopes */
    t[29] = 32;
    put16(t, GOAL, 512);
    put16(t, TORQUE_LIMIT, 1023);
    put16(t, PRESENT, 512);
    t[42] = 120;      /* 12.0 V */
    t[43] = 32;       /* degrees C */
    put16(t, 48, 32); /* punch */
}

const char *emu_servo_register_name(uint8_t a)
{
    switch (a) {
    case ID: return "ID";
    case BAUD: return "Baud Rate";
    case RETURN_DELAY: return "Return Delay Time";
    case CW_LIMIT: return "CW Angle Limit";
    case CCW_LIMIT: return "CCW Angle Limit";
    case STATUS_RETURN: return "Status Return Level";
    case TORQUE_ENABLE: return "Torque Enable";
    case 25: return "LED";
    case GOAL: return "Goal Position";
    case 32: return "Moving Speed";
    case TORQUE_LIMIT: return "Torque Limit";
    case PRESENT: return "Present Position";
    default: return "register";
    }
}

void emu_servo_set_present(emu_servo_t *s, uint16_t position, int speed, int load, int moving)
{
    put16(s->table, PRESENT, position);
    put16(s->table, 38, (uint16_t)(speed < 0 ? 1024 + (-speed & 1023) : (speed & 1023)));
    put16(s->table, 40, (uint16_t)(load < 0 ? 1024 + (-load & 1023) : (load & 1023)));
    s->table[46] = (uint8_t)(moving != 0);
}

uint32_t emu_servo_return_delay_us(const emu_servo_t *s) { return 2u * s->table[RETURN_DELAY]; }

static void status(emu_servo_t *s, uint8_t error, const uint8_t *params, uint8_t n)
{
    uint8_t sum, i;
    if (s->table[ALARM_SHUTDOWN] & s->injected_error) s->table[TORQUE_ENABLE] = 0; /* alarm shutdown */
    error |= s->injected_error;
    s->reply[0] = 0xFF;
    s->reply[1] = 0xFF;
    s->reply[2] = s->table[ID];
    s->reply[3] = (uint8_t)(n + 2);
    s->reply[4] = error;
    sum = (uint8_t)(s->reply[2] + s->reply[3] + error);
    for (i = 0; i < n; ++i) {
        s->reply[5 + i] = params[i];
        sum = (uint8_t)(sum + params[i]);
    }
    s->reply[5 + n] = (uint8_t)~sum;
    s->reply_len = (uint8_t)(6 + n);
}

/* WRITE: RAM and EEPROM areas alike (EEPROM writes are locked while torque is on in later models;
 * the RX-24F takes them). Read-only registers (model, version, present values) are a range error. */
static uint8_t write(emu_servo_t *s, uint8_t a, const uint8_t *d, uint8_t n)
{
    if (n == 0 || a + n > EMU_SERVO_TABLE || a < 3 || (a < 48 && a + n > PRESENT && a < LOCK)) return E_RANGE;
    if (a <= GOAL + 1 && a + n > GOAL) { /* a goal outside the angle limits is refused (joint mode) */
        uint8_t t[EMU_SERVO_TABLE];
        uint16_t goal, cw = emu_servo_u16(s, CW_LIMIT), ccw = emu_servo_u16(s, CCW_LIMIT);
        memcpy(t, s->table, sizeof t);
        memcpy(t + a, d, n);
        goal = (uint16_t)(t[GOAL] | (t[GOAL + 1] << 8));
        if ((cw || ccw) && (goal < cw || goal > ccw)) return E_ANGLE;
    }
    memcpy(s->table + a, d, n);
    s->wrote_addr = a;
    s->wrote_len = n;
    ++s->writes;
    return 0;
}

static int answer(emu_servo_t *s, uint8_t inst)
{
    uint8_t level = s->table[STATUS_RETURN];
    if (s->silent) return 2;
    if (level == 0 && inst != 0x01) return 2;
    if (level == 1 && inst != 0x02 && inst != 0x01) return 2;
    return 1;
}

static int packet(emu_servo_t *s)
{
    uint8_t id = s->buf[2], len = s->buf[3], inst = s->buf[4], sum = 0, *p = s->buf + 5, np = (uint8_t)(len - 2), i;
    uint8_t err;
    for (i = 2; i < len + 3; ++i) sum = (uint8_t)(sum + s->buf[i]);
    ++s->packets;
    if (id != s->table[ID] && id != 0xFE) {
        ++s->foreign;
        return 0;
    }
    sum = (uint8_t)~sum;
    if (sum != s->buf[len + 3]) {
        ++s->checksum_errors;
        if (id == 0xFE) return 0;
        status(s, E_CHECKSUM, 0, 0);
        return answer(s, inst);
    }
    switch (inst) {
    case 0x01: /* PING */
        status(s, 0, 0, 0);
        break;
    case 0x02: /* READ addr, length */
        if (np != 2 || p[0] + p[1] > EMU_SERVO_TABLE || p[1] > 58) status(s, E_RANGE, 0, 0);
        else status(s, 0, s->table + p[0], p[1]);
        break;
    case 0x03: /* WRITE addr, data... */
        err = np >= 2 ? write(s, p[0], p + 1, (uint8_t)(np - 1)) : E_RANGE;
        status(s, err, 0, 0);
        break;
    default:
        status(s, E_INSTRUCTION, 0, 0);
        break;
    }
    return id == 0xFE ? 2 : answer(s, inst);
}

int emu_servo_rx(emu_servo_t *s, uint8_t b)
{
    if (s->n == 0 && b != 0xFF) return 0;
    if (s->n == 1 && b != 0xFF) {
        s->n = 0;
        return 0;
    }
    if (s->n == 2 && b == 0xFF) return 0; /* extra preamble byte */
    s->buf[s->n++] = b;
    if (s->n >= 4 && s->buf[3] < 2) { /* LEN below 2 cannot be a packet */
        s->n = 0;
        return 0;
    }
    if (s->n >= 4 && s->n == s->buf[3] + 4u) {
        s->n = 0;
        return packet(s);
    }
    return 0;
}
