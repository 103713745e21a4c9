/* The bench device's state machine in plain C99: modes, the watchdog, command handling and the
 * telemetry it reports, exactly as hil/virtual_bench/device.py defines them (the Python stand-in
 * and this file are two implementations of one behaviour, docs/hil-protocol.md). No I/O and no
 * clock: every call gets now_us (the device's microsecond clock, wrapping at 2^32), so the host
 * tests drive it tick by tick and check the watchdog timing to the microsecond.
 *
 * States: DISARMED (boot, torque off) -> ARM -> ARMED (follows setpoints) -> SAFE (legs straight,
 * torque on; by command or by the watchdog) -> TORQUE_OFF (limp). ARM is accepted from every state.
 * The servo is not driven from here: dev_t.servo_dirty tells the glue what to write. */
#ifndef DEVICE_H
#define DEVICE_H

#include <stdint.h>

#include "protocol.h"

#define DEV_SERVO_CENTER 512u
#define DEV_SERVO_MIN 204u /* 512 - 308: about -90 degrees */
#define DEV_SERVO_MAX 820u /* 512 + 308 */
#define DEV_SERVO_MODEL_RX24F 24u
#define DEV_FW_MAJOR 0u
#define DEV_FW_MINOR 1u
#define DEV_FW_PATCH 0u

enum { DEV_DIRTY_GOAL = 1u, DEV_DIRTY_TORQUE = 2u };

typedef struct {
    uint32_t tick_us;        /* 2000 */
    uint8_t watchdog_ticks;  /* 5 */
    uint16_t torque_off_ms;  /* 1000 */
    uint32_t encoder_cpr;    /* 4096 */
    uint8_t version;         /* HP_PROTOCOL_VERSION */
} dev_config_t;

/* One tick's servo reading (the glue's Dynamixel exchange). */
typedef struct {
    uint8_t answered;   /* a valid status packet came back this tick */
    uint16_t position;  /* raw Present Position (the last good one if !answered) */
    int16_t speed, load;
    uint8_t error;      /* status packet error bits */
} dev_servo_t;

typedef struct {
    dev_config_t cfg;
    uint32_t boot_id;
    uint16_t seq;
    uint32_t tick;
    uint8_t torque_on, armed, safe, watchdog, goal_clamped, encoder_zeroed, have_cmd, prev_have_cmd;
    uint8_t servo_dirty; /* DEV_DIRTY_* bits: what the servo must be told; the glue clears them */
    uint8_t refusal_answered; /* a refused SETPOINT was answered since the last telemetry: others go unanswered */
    uint16_t goal;
    int32_t encoder_zero;
    uint16_t last_cmd_seq, prev_cmd_seq; /* prev_*: the command before the last (dev_telemetry) */
    uint32_t last_cmd_us, prev_cmd_us, last_host_frame_us, safe_since_us;
} dev_t;

void dev_init(dev_t *d, const dev_config_t *cfg, uint32_t boot_id, uint32_t now_us);
uint16_t dev_status(const dev_t *d);

/* The INFO frame: in answer to the HELLO hello (its type and seq in ref_type / ref_seq), or
 * unsolicited at boot (hello 0: ref_type and ref_seq 0). */
void dev_info(dev_t *d, uint32_t now_us, const hp_msg_t *hello, hp_msg_t *out);

/* One valid host frame. raw_encoder: the count now (SET_ENCODER_ZERO takes it). Returns 1 when
 * *reply holds a frame to send. */
int dev_handle(dev_t *d, const hp_msg_t *in, uint32_t now_us, int32_t raw_encoder, hp_msg_t *reply);

/* The ERROR answering a frame of another protocol version (the decoder's rej_version): ref_type and
 * ref_seq are that frame's (the decoder's last_foreign_type / last_foreign_seq). */
void dev_version_mismatch(dev_t *d, uint32_t now_us, uint8_t ref_type, uint16_t ref_seq, hp_msg_t *out);

/* The tick's two calls take its sample instant at_us, the Timer1 match at which the glue latched
 * raw_encoder (in the timer's interrupt), not the time the loop got to serve it: the telemetry
 * carries the sample instant, and a frame decoded between the match and the service counts for
 * the next tick (its age is 0 here, and its seq is reported from the next telemetry on).
 *
 * At every tick, before the telemetry: the watchdog and the SAFE -> TORQUE_OFF timeout. */
void dev_check_watchdog(dev_t *d, uint32_t at_us);

/* Telemetry of this tick, stamped at_us (then the tick count advances). */
void dev_telemetry(dev_t *d, uint32_t at_us, int32_t raw_encoder, const dev_servo_t *servo, hp_msg_t *out);

/* ERROR SERVO_FAULT: sent once when the servo starts reporting error bits or stops answering
 * (detail: the error bits, or 0x100 for no answer). */
void dev_servo_fault(dev_t *d, uint32_t now_us, int32_t detail, hp_msg_t *out);

#endif
