/* See device.h. */
#include "device.h"

#include <string.h>

static void stamp(dev_t *d, hp_msg_t *m, uint8_t type, uint32_t now_us)
{
    m->version = d->cfg.version;
    m->type = type;
    m->seq = d->seq++;
    m->timestamp_us = now_us;
}

/* now - then in microseconds, wrap-safe for spans below 35 minutes; 0 when `then` is later: a
 * tick's instant is its timer match, and a frame decoded while the tick waited to be served
 * is later than it. */
static uint32_t since(uint32_t now_us, uint32_t then_us)
{
    int32_t d = (int32_t)(now_us - then_us);
    return d > 0 ? (uint32_t)d : 0u;
}

static void note_command(dev_t *d, uint32_t now_us)
{
    d->prev_cmd_seq = d->last_cmd_seq;
    d->prev_cmd_us = d->last_cmd_us;
    d->prev_have_cmd = d->have_cmd;
    d->have_cmd = 1;
    d->last_cmd_us = now_us;
}

void dev_init(dev_t *d, const dev_config_t *cfg, uint32_t boot_id, uint32_t now_us)
{
    memset(d, 0, sizeof *d);
    d->cfg = *cfg;
    d->boot_id = boot_id;
    d->goal = DEV_SERVO_CENTER;
    d->last_host_frame_us = now_us;
    d->safe_since_us = now_us;
    d->servo_dirty = DEV_DIRTY_GOAL | DEV_DIRTY_TORQUE; /* boot: torque off, goal centred */
}

uint16_t dev_status(const dev_t *d)
{
    uint16_t s = 0;
    if (d->watchdog) s |= HP_ST_WATCHDOG;
    if (d->torque_on) s |= HP_ST_TORQUE_ENABLED;
    if (d->armed) s |= HP_ST_ARMED;
    if (d->safe) s |= HP_ST_SAFE;
    if (d->goal_clamped) s |= HP_ST_GOAL_CLAMPED;
    if (d->encoder_zeroed) s |= HP_ST_ENCODER_ZEROED;
    return s;
}

void dev_info(dev_t *d, uint32_t now_us, const hp_msg_t *hello, hp_msg_t *out)
{
    hp_info_t *i = &out->u.info;
    stamp(d, out, HP_INFO, now_us);
    i->fw_major = DEV_FW_MAJOR;
    i->fw_minor = DEV_FW_MINOR;
    i->fw_patch = DEV_FW_PATCH;
    i->encoder_cpr = d->cfg.encoder_cpr;
    i->servo_model = DEV_SERVO_MODEL_RX24F;
    i->servo_center = DEV_SERVO_CENTER;
    i->servo_min = DEV_SERVO_MIN;
    i->servo_max = DEV_SERVO_MAX;
    i->servo_max_count = 1023;
    i->servo_range_cdeg = 30000;
    i->tick_us = d->cfg.tick_us;
    i->watchdog_ticks = d->cfg.watchdog_ticks;
    i->torque_off_ms = d->cfg.torque_off_ms;
    i->boot_id = d->boot_id;
    i->ref_type = hello ? hello->type : 0;
    i->ref_seq = hello ? hello->seq : 0;
}

static void error(dev_t *d, hp_msg_t *out, uint32_t now_us, uint8_t code, const hp_msg_t *ref, int32_t detail)
{
    stamp(d, out, HP_ERROR, now_us);
    out->u.error.code = code;
    out->u.error.ref_type = ref ? ref->type : 0;
    out->u.error.ref_seq = ref ? ref->seq : 0;
    out->u.error.detail = detail;
}

static void set_goal(dev_t *d, uint16_t goal)
{
    if (goal != d->goal) {
        d->goal = goal;
        d->servo_dirty |= DEV_DIRTY_GOAL;
    }
}

static void set_torque(dev_t *d, uint8_t on)
{
    if (on != d->torque_on) {
        d->torque_on = on;
        d->servo_dirty |= DEV_DIRTY_TORQUE;
    }
}

static void enter_safe(dev_t *d, uint32_t now_us)
{
    d->armed = 0;
    d->safe = 1;
    set_torque(d, 1);
    d->safe_since_us = now_us;
    set_goal(d, DEV_SERVO_CENTER);
}

static void torque_off(dev_t *d)
{
    d->armed = 0;
    d->safe = 0;
    set_torque(d, 0);
}

static int mode(dev_t *d, const hp_msg_t *in, uint32_t now_us, int32_t raw_encoder, hp_msg_t *reply)
{
    switch (in->u.mode.mode) {
    case HP_MODE_ARM:
        set_torque(d, 1);
        d->armed = 1;
        d->safe = 0;
        d->watchdog = 0;
        note_command(d, now_us); /* arming is a command: the watchdog runs from here */
        break;
    case HP_MODE_SAFE:
        enter_safe(d, now_us);
        break;
    case HP_MODE_TORQUE_OFF:
        torque_off(d);
        break;
    case HP_MODE_SET_ENCODER_ZERO:
        if (d->armed) {
            error(d, reply, now_us, HP_ERR_BAD_STATE, in, in->u.mode.mode);
            return 1;
        }
        d->encoder_zero = raw_encoder;
        d->encoder_zeroed = 1;
        break;
    default:
        error(d, reply, now_us, HP_ERR_BAD_ARGUMENT, in, in->u.mode.mode);
        return 1;
    }
    stamp(d, reply, HP_ACK, now_us);
    reply->u.ack.acked_type = in->type;
    reply->u.ack.acked_seq = in->seq;
    return 1;
}

/* A refused SETPOINT: answered by ERROR only if none was since the last telemetry (one a tick). */
static int refuse_setpoint(dev_t *d, const hp_msg_t *in, uint32_t now_us, uint8_t code, int32_t detail, hp_msg_t *reply)
{
    if (d->refusal_answered) return 0;
    d->refusal_answered = 1;
    error(d, reply, now_us, code, in, detail);
    return 1;
}

int dev_handle(dev_t *d, const hp_msg_t *in, uint32_t now_us, int32_t raw_encoder, hp_msg_t *reply)
{
    d->last_host_frame_us = now_us;
    switch (in->type) {
    case HP_SETPOINT: {
        uint16_t want = in->u.setpoint.goal_position, goal = want;
        if (!d->armed) return refuse_setpoint(d, in, now_us, HP_ERR_NOT_ARMED, dev_status(d), reply);
        if ((int32_t)(in->u.setpoint.answers_tick - d->tick) >= 0) /* a tick not sent yet */
            return refuse_setpoint(d, in, now_us, HP_ERR_BAD_ARGUMENT, (int32_t)in->u.setpoint.answers_tick, reply);
        if (goal < DEV_SERVO_MIN) goal = DEV_SERVO_MIN;
        if (goal > DEV_SERVO_MAX) goal = DEV_SERVO_MAX;
        d->goal_clamped = goal != want;
        set_goal(d, goal);
        note_command(d, now_us);
        d->last_cmd_seq = in->seq;
        return 0;
    }
    case HP_MODE:
        return mode(d, in, now_us, raw_encoder, reply);
    case HP_HELLO:
        dev_info(d, now_us, in, reply);
        return 1;
    case HP_ERROR: /* the host refused something of ours: never answered (no ping-pong) */
        return 0;
    default:
        error(d, reply, now_us, HP_ERR_BAD_ARGUMENT, in, in->type);
        return 1;
    }
}

void dev_version_mismatch(dev_t *d, uint32_t now_us, uint8_t ref_type, uint16_t ref_seq, hp_msg_t *out)
{
    error(d, out, now_us, HP_ERR_VERSION_MISMATCH, 0, d->cfg.version);
    out->u.error.ref_type = ref_type;
    out->u.error.ref_seq = ref_seq;
}

void dev_check_watchdog(dev_t *d, uint32_t at_us)
{
    uint32_t quiet_from;
    if (d->armed && d->have_cmd && since(at_us, d->last_cmd_us) > (uint32_t)d->cfg.watchdog_ticks * d->cfg.tick_us) {
        d->watchdog = 1;
        enter_safe(d, at_us);
    }
    /* the later of entering SAFE and the last host frame */
    quiet_from = (int32_t)(d->last_host_frame_us - d->safe_since_us) > 0 ? d->last_host_frame_us : d->safe_since_us;
    if (d->safe && since(at_us, quiet_from) >= (uint32_t)d->cfg.torque_off_ms * 1000u) torque_off(d);
}

void dev_telemetry(dev_t *d, uint32_t at_us, int32_t raw_encoder, const dev_servo_t *servo, hp_msg_t *out)
{
    hp_telemetry_t *t = &out->u.telemetry;
    uint16_t status = dev_status(d);
    /* the last command decoded at or before the sample instant: one decoded after it, while the
     * tick waited to be served, is the next tick's */
    int later = d->have_cmd && (int32_t)(d->last_cmd_us - at_us) > 0;
    uint8_t have = later ? d->prev_have_cmd : d->have_cmd;
    uint16_t seq = later ? d->prev_cmd_seq : d->last_cmd_seq;
    uint32_t age = since(at_us, later ? d->prev_cmd_us : d->last_cmd_us);
    stamp(d, out, HP_TELEMETRY, at_us);
    d->refusal_answered = 0;
    if (servo->answered) status |= HP_ST_SPEED_VALID | HP_ST_LOAD_VALID;
    else status |= HP_ST_SERVO_TIMEOUT;
    if (servo->position > 1023u) status |= HP_ST_SERVO_RANGE;
    t->tick = d->tick++;
    t->encoder = raw_encoder - d->encoder_zero;
    t->servo_position = servo->position;
    t->servo_speed = servo->answered ? servo->speed : 0;
    t->servo_load = servo->answered ? servo->load : 0;
    t->goal_position = d->goal;
    t->status = status;
    t->servo_error = servo->error;
    t->last_cmd_seq = seq;
    t->last_cmd_age_us = (uint16_t)((!have || age > 0xFFFFu) ? 0xFFFFu : age);
}

void dev_servo_fault(dev_t *d, uint32_t now_us, int32_t detail, hp_msg_t *out)
{
    error(d, out, now_us, HP_ERR_SERVO_FAULT, 0, detail);
}
