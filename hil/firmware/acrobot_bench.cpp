/* The SUGAR bench firmware for an Arduino Mega 2560: the Arduino glue around the plain C modules
 * (protocol.c frames, device.c state machine and watchdog, dynamixel.c servo packets).
 *
 *   UART0 (USB, 1 Mbaud)   host link, docs/hil-protocol.md
 *   UART1 (TX1 D18, RX1 D19, 500 kbps) Dynamixel RX-24F, half-duplex through a 74LS241:
 *                          D22 (PA0) = direction, HIGH transmit, LOW receive
 *   D2 (INT4, PE4) = encoder A, D3 (INT5, PE5) = encoder B, x4 quadrature decoding
 *   Timer1 CTC, 2 ms       the tick: watchdog, servo exchange, telemetry
 *   D13 LED                on while armed
 *
 * Per tick: the watchdog is checked, pending servo writes go out (goal, torque), Present
 * Position/Speed/Load are read (one READ of 6 bytes), and telemetry is sent. Between ticks the
 * loop decodes host frames as they arrive; a setpoint's goal is written to the servo at once. */
#include <Arduino.h>
#include <avr/eeprom.h>
#include <util/atomic.h>

extern "C" {
#include "device.h"
#include "dynamixel.h"
#include "protocol.h"
}

static const uint8_t PIN_DXL_DIR = 22;     /* PA0 */
static const uint8_t PIN_LED = 13;
static const uint8_t SERVO_ID = 1;
static const uint8_t SERVO_RETURN_DELAY = 10;  /* x 2 us: the servo answers 20 us after the packet */
static const uint16_t SERVO_TIMEOUT_US = 600;  /* return delay + a 12-byte status at 500 kbps + margin */
static const uint32_t BOOT_ID_EEPROM = 0;      /* a boot counter: every boot gets a new boot_id */

/* ------------------------------------------------------------------ encoder (INT4/INT5) */
static volatile int32_t enc_count;
static volatile uint8_t enc_state;
/* (previous << 2 | current), state = A | B << 1; A leading B counts up */
static const int8_t QDEC[16] = {0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0};

static inline void enc_edge(void)
{
    uint8_t s = (PINE >> 4) & 3u;
    enc_count += QDEC[(enc_state << 2) | s];
    enc_state = s;
}
ISR(INT4_vect) { enc_edge(); }
ISR(INT5_vect) { enc_edge(); }

static int32_t enc_read(void)
{
    int32_t c;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { c = enc_count; }
    return c;
}

/* ------------------------------------------------------------------ the 2 ms tick (Timer1) */
static volatile uint8_t ticks_pending;
ISR(TIMER1_COMPA_vect) { ++ticks_pending; }

/* ------------------------------------------------------------------ host link */
static hp_decoder_t decoder;
static dev_t dev;

static void send(const hp_msg_t *m)
{
    uint8_t wire[HP_MAX_WIRE];
    size_t n = hp_encode(m, wire, sizeof wire);
    Serial.write(wire, n);
}

/* ------------------------------------------------------------------ Dynamixel, half-duplex */
static dxl_parser_t dxl;
static dev_servo_t servo = {0, DEV_SERVO_CENTER, 0, 0, 0};

/* Sends an instruction and waits for its status (n_params data bytes). The direction pin goes
 * to receive only once the last stop bit left (Serial1.flush waits for TXC1). */
static dxl_result_t dxl_transaction(const uint8_t *pkt, size_t n, uint8_t n_params)
{
    uint32_t t0;
    while (Serial1.available()) Serial1.read();
    digitalWrite(PIN_DXL_DIR, HIGH);
    Serial1.write(pkt, n);
    Serial1.flush();
    digitalWrite(PIN_DXL_DIR, LOW);
    dxl_parser_reset(&dxl);
    t0 = micros();
    while (micros() - t0 < SERVO_TIMEOUT_US) {
        int c = Serial1.read();
        if (c < 0) continue;
        int r = dxl_parser_feed(&dxl, (uint8_t)c);
        if (r == DXL_STATUS) return dxl_check_status(&dxl, SERVO_ID, n_params);
        if (r < 0) return DXL_CORRUPT;
    }
    return DXL_TIMEOUT;
}

static void servo_outcome(dxl_result_t r)
{
    servo.answered = r == DXL_OK;
    if (r == DXL_OK) servo.error = dxl.error;
}

static void servo_write_u16(uint8_t address, uint16_t value)
{
    uint8_t pkt[DXL_MAX_PACKET];
    servo_outcome(dxl_transaction(pkt, dxl_write_u16(pkt, sizeof pkt, SERVO_ID, address, value), 0));
}

static void servo_write_u8(uint8_t address, uint8_t value)
{
    uint8_t pkt[DXL_MAX_PACKET];
    servo_outcome(dxl_transaction(pkt, dxl_write_u8(pkt, sizeof pkt, SERVO_ID, address, value), 0));
}

/* What the state machine changed: torque on goes after the goal (no jump to a stale goal). */
static void servo_apply(void)
{
    uint8_t dirty = dev.servo_dirty;
    dev.servo_dirty = 0;
    if ((dirty & DEV_DIRTY_TORQUE) && !dev.torque_on) servo_write_u8(DXL_TORQUE_ENABLE, 0);
    if (dirty & DEV_DIRTY_GOAL) servo_write_u16(DXL_GOAL_POSITION, dev.goal);
    if ((dirty & DEV_DIRTY_TORQUE) && dev.torque_on) servo_write_u8(DXL_TORQUE_ENABLE, 1);
    digitalWrite(PIN_LED, dev.armed ? HIGH : LOW);
}

static void servo_read_state(void)
{
    uint8_t pkt[DXL_MAX_PACKET];
    dxl_result_t r = dxl_transaction(pkt, dxl_read(pkt, sizeof pkt, SERVO_ID, DXL_PRESENT_POSITION, 6), 6);
    servo_outcome(r);
    if (r == DXL_OK) {
        servo.position = dxl_param_u16(&dxl, 0);
        servo.speed = dxl_signed10(dxl_param_u16(&dxl, 2));
        servo.load = dxl_signed10(dxl_param_u16(&dxl, 4));
    }
}

static void servo_setup(void)
{
    uint8_t pkt[DXL_MAX_PACKET];
    /* Return Delay Time lives in the servo's EEPROM: written only when it differs */
    if (dxl_transaction(pkt, dxl_read(pkt, sizeof pkt, SERVO_ID, DXL_RETURN_DELAY, 1), 1) != DXL_OK || dxl.params[0] != SERVO_RETURN_DELAY)
        servo_write_u8(DXL_RETURN_DELAY, SERVO_RETURN_DELAY);
    servo_write_u16(DXL_MOVING_SPEED, 0);     /* no speed limit: the servo's PID alone */
    servo_write_u16(DXL_TORQUE_LIMIT, 1023);  /* full stall torque */
}

/* ------------------------------------------------------------------ setup / loop */
static uint32_t next_boot_id(void)
{
    uint32_t n = eeprom_read_dword((uint32_t *)BOOT_ID_EEPROM) + 1u;
    eeprom_update_dword((uint32_t *)BOOT_ID_EEPROM, n);
    return n * 2654435761UL; /* spread the counter over 32 bits (Knuth's multiplicative hash) */
}

void setup()
{
    static const dev_config_t cfg = {2000, 5, 1000, 4096, HP_PROTOCOL_VERSION};
    hp_msg_t m;
    pinMode(PIN_LED, OUTPUT);
    pinMode(PIN_DXL_DIR, OUTPUT);
    digitalWrite(PIN_DXL_DIR, LOW);
    pinMode(2, INPUT_PULLUP);
    pinMode(3, INPUT_PULLUP);
    enc_state = (PINE >> 4) & 3u;
    EICRB = (EICRB & ~0x0Fu) | _BV(ISC40) | _BV(ISC50); /* INT4, INT5 on any edge */
    EIFR = _BV(INTF4) | _BV(INTF5);
    EIMSK |= _BV(INT4) | _BV(INT5);

    Serial.begin(1000000);
    Serial1.begin(500000);
    hp_decoder_init(&decoder, HP_PROTOCOL_VERSION);
    dev_init(&dev, &cfg, next_boot_id(), micros());
    servo_setup();
    servo_apply(); /* torque off, goal centred */

    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11); /* CTC, clk/8: 0.5 us per count */
    OCR1A = (uint16_t)(cfg.tick_us * 2u - 1u);
    TCNT1 = 0;
    TIMSK1 = _BV(OCIE1A);

    dev_info(&dev, micros(), &m); /* unsolicited at boot: a new boot_id tells the host we rebooted */
    send(&m);
}

static void on_host_byte(uint8_t b)
{
    hp_msg_t in, reply;
    uint32_t version_rejects = decoder.stats.rej_version;
    if (hp_decoder_feed(&decoder, b, &in)) {
        if (dev_handle(&dev, &in, micros(), enc_read(), &reply)) send(&reply);
        servo_apply();
    } else if (decoder.stats.rej_version != version_rejects) {
        dev_version_mismatch(&dev, micros(), &reply);
        send(&reply);
    }
}

static void on_tick(void)
{
    static uint8_t fault_reported;
    hp_msg_t m;
    uint32_t now = micros();
    int32_t raw = enc_read();
    dev_check_watchdog(&dev, now);
    servo_apply();
    servo_read_state();
    dev_telemetry(&dev, now, raw, &servo, &m);
    send(&m);
    if ((servo.error || !servo.answered) && !fault_reported) {
        dev_servo_fault(&dev, micros(), servo.answered ? servo.error : 0x100, &m);
        send(&m);
    }
    fault_reported = servo.error || !servo.answered;
}

void loop()
{
    uint8_t pending;
    while (Serial.available() > 0) on_host_byte((uint8_t)Serial.read());
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        pending = ticks_pending;
        ticks_pending = 0;
    }
    if (pending) on_tick(); /* a late tick is one tick: telemetry counts ticks served, not timer periods */
}
