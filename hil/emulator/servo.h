/* An emulated Dynamixel RX-24F at the Protocol 1.0 level: it parses instruction packets off the
 * bus, holds the control table, and builds the status packets the real servo sends (error bits,
 * status return level, broadcast silence). Written independently of the firmware's dynamixel.c, so
 * a misreading of the protocol in one is not mirrored by the other. No I/O and no clock: the
 * harness times the bytes (return delay, byte times) and watches the direction pin. */
#ifndef EMU_SERVO_H
#define EMU_SERVO_H

#include <stdint.h>

#define EMU_SERVO_TABLE 50

typedef struct {
    uint8_t table[EMU_SERVO_TABLE];
    uint8_t buf[260];
    uint16_t n;
    uint8_t reply[64];
    uint8_t reply_len;
    uint8_t injected_error; /* fault injection: these error bits in every status from now on */
    uint8_t silent;         /* fault injection: no status packets at all */
    /* the last WRITE that changed the table, for the harness's log */
    uint8_t wrote_addr, wrote_len;
    uint32_t packets, checksum_errors, foreign, writes;
} emu_servo_t;

void emu_servo_init(emu_servo_t *s, uint8_t id, uint16_t cw_limit, uint16_t ccw_limit);
/* One byte off the bus. Returns 1 when it ended a packet this servo answers (reply, reply_len
 * hold the status packet), 2 when it ended a packet it applied without answering, else 0. */
int emu_servo_rx(emu_servo_t *s, uint8_t byte);
uint16_t emu_servo_u16(const emu_servo_t *s, uint8_t addr);
/* Present Position / Speed / Load (signed: bit 10 carries the sign) as the sensors see them. */
void emu_servo_set_present(emu_servo_t *s, uint16_t position, int speed, int load, int moving);
uint32_t emu_servo_return_delay_us(const emu_servo_t *s);
const char *emu_servo_register_name(uint8_t addr);

#endif
