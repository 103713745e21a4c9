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
 * Per tick: the watchdog is checked and telemetry is sent at once (the encoder count now, the servo
 * as read half a tick before: one READ of Present Position/Speed/Load, 6 bytes); what the
 * watchdog changed is then written to the servo. Between ticks the loop decodes host frames as
 * they arrive; a setpoint's goal is written to the servo at once. */
#include <Arduino.h>
#include <avr/eeprom.h>
#include <avr/sleep.h>
#include <util/atomic.h>

extern "C" {
#include "device.h"
#include "dynamixel.h"
#include "protocol.h"
}

static const uint8_t PIN_DXL_DIR = 22;     /* PA0 */
static const uint8_t PIN_LED = 13;
static const uint8_t SERVO_ID = 1;
/* x 2 us: the servo answers 50 us after the packet. 20 us was too short: with encoder, host and
 * timer interrupts in a burst the loop reached the direction switch up to ~40 us after the last
 * stop bit (bus contention in the emulator, 4 runs in 6 at one moment of start-up); 50 us cost
 * 60 us per transaction and none was seen since. */
static const uint8_t SERVO_RETURN_DELAY = 25;
static const uint16_t SERVO_TIMEOUT_US = 600;  /* return delay 50 us + a 12-byte status at 500 kbps (240 us) + margin */
static const uint16_t SERVO_BOOT_TIMEOUT_US = 900; /* before the Return Delay Time is set: a 7-byte status after up to 508 us */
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
/* Timer1 runs at 1 ms: the odd matches start the servo read, the even ones are the ticks. The
 * reading is then ready at the tick and telemetry leaves at once (sampling the servo at the tick
 * instead held telemetry back by the 0.45 ms read, one fifth of the host's reply window). */
static volatile uint8_t ticks_pending, read_due;
static volatile uint32_t timer_periods; /* Timer1 compare matches (half ticks) since setup */
ISR(TIMER1_COMPA_vect)
{
    if (++timer_periods & 1u) read_due = 1;
    else ++ticks_pending;
}

/* The device clock [us]: Timer1 periods and the count within the period (0.5 us resolution), the
 * same clock as the tick. Why not micros(): it derives from timer0's overflow interrupt, and its
 * readings jumped by about half a millisecond against the tick when host frames arrived (seen
 * in the emulator's telemetry timestamps). */
static uint32_t clock_us(void)
{
    uint32_t periods;
    uint16_t count;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        periods = timer_periods;
        count = TCNT1;
        if ((TIFR1 & _BV(OCF1A)) && count < 1000u) ++periods; /* the match happened, its ISR not yet */
    }
    return periods * 1000u + count / 2u;
}

/* A one-shot alarm on Timer1's compare B (us < 1000, one half tick): waits sleep instead of spinning, so
 * the CPU idles between bus bytes (and the emulator skips those cycles). */
static volatile uint8_t alarm_fired;
ISR(TIMER1_COMPB_vect)
{
    alarm_fired = 1;
    TIMSK1 &= (uint8_t)~_BV(OCIE1B);
}

static void alarm_in(uint16_t us)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        uint16_t at = TCNT1 + 2u * us;
        OCR1B = at >= 2000u ? at - 2000u : at;
        alarm_fired = 0;
        TIFR1 = _BV(OCF1B);
        TIMSK1 |= _BV(OCIE1B);
    }
}

static void alarm_cancel(void) { TIMSK1 &= (uint8_t)~_BV(OCIE1B); }

/* Sleep (idle) unless `ready` already holds; any interrupt wakes. The test runs with interrupts
 * off and SEI's one-instruction delay covers SLEEP, so a wake-up cannot slip in between. */
#define IDLE_UNLESS(ready)                                                                         \
    do {                                                                                           \
        cli();                                                                                     \
        if (!(ready)) {                                                                            \
            sleep_enable();                                                                        \
            sei();                                                                                 \
            sleep_cpu();                                                                           \
            sleep_disable();                                                                       \
        }                                                                                          \
        sei();                                                                                     \
    } while (0)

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

/* Sends an instruction and waits for its status (n_params data bytes).
 * The bus turns to "receive" right after the last stop bit, with interrupts held off for that last
 * byte time only (<= 20 us; encoder edges and host bytes are latched by the hardware meanwhile):
 * the servo answers after its Return Delay Time (50 us here), and a switch after Serial1.flush()
 * with interrupts on lost that race when a telemetry frame and encoder edges were being served
 * (bus contention, seen in the emulator: 2 replies in 1 s). */
static dxl_result_t dxl_transaction(const uint8_t *pkt, size_t n, uint8_t n_params, uint16_t timeout_us)
{
    while (Serial1.available()) Serial1.read();
    digitalWrite(PIN_DXL_DIR, HIGH);
    Serial1.write(pkt, n);
    while (UCSR1B & _BV(UDRIE1)) IDLE_UNLESS(!(UCSR1B & _BV(UDRIE1))); /* the last byte is in UDR1 */
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        /* Bounded: TXC1 is due one byte time (20 us) after the last byte entered UDR1. Unbounded, a
         * TXC1 that never came hung the device with interrupts off (seen once in 3 runs of
         * hil_emulated under simavr: the servo answered into a bus still driven, then nothing);
         * after 50 us the bus turns to receive anyway (the emulator logs it if a byte was cut). */
        uint16_t start = TCNT1;
        while (!(UCSR1A & _BV(TXC1))) {
            uint16_t now = TCNT1;
            if ((uint16_t)(now >= start ? now - start : now + 2000u - start) > 100u) break; /* 0.5 us counts */
        }
        PORTA &= (uint8_t)~_BV(PA0); /* D22 low: receive */
    }
    dxl_parser_reset(&dxl);
    alarm_in(timeout_us);
    for (;;) {
        int c = Serial1.read();
        if (c >= 0) {
            int r = dxl_parser_feed(&dxl, (uint8_t)c);
            if (r == DXL_MORE) continue;
            alarm_cancel();
            return r == DXL_STATUS ? dxl_check_status(&dxl, SERVO_ID, n_params) : DXL_CORRUPT;
        }
        if (alarm_fired) return DXL_TIMEOUT;
        IDLE_UNLESS(Serial1.available() || alarm_fired);
    }
}

static void servo_outcome(dxl_result_t r)
{
    servo.answered = r == DXL_OK;
    if (r == DXL_OK) servo.error = dxl.error;
}

static void servo_write_u16(uint8_t address, uint16_t value)
{
    uint8_t pkt[DXL_MAX_PACKET];
    servo_outcome(dxl_transaction(pkt, dxl_write_u16(pkt, sizeof pkt, SERVO_ID, address, value), 0, SERVO_TIMEOUT_US));
}

static void servo_write_u8(uint8_t address, uint8_t value)
{
    uint8_t pkt[DXL_MAX_PACKET];
    servo_outcome(dxl_transaction(pkt, dxl_write_u8(pkt, sizeof pkt, SERVO_ID, address, value), 0, SERVO_TIMEOUT_US));
}

/* What the state machine changed: torque on goes after the goal (no jump to a stale goal). */
static void servo_apply(void)
{
    uint8_t dirty = dev.servo_dirty;
    dev.servo_dirty = 0;
    if ((dirty & DEV_DIRTY_TORQUE) && !dev.torque_on) servo_write_u8(DXL_TORQUE_ENABLE, 0);
    if (dirty & DEV_DIRTY_GOAL) servo_write_u16(DXL_GOAL_POSITION, dev.goal);
    if ((dirty & DEV_DIRTY_TORQUE) && dev.torque_on) servo_write_u8(DXL_TORQUE_ENABLE, 1);
    if (dirty) digitalWrite(PIN_LED, dev.armed ? HIGH : LOW);
}

static void servo_read_state(void)
{
    uint8_t pkt[DXL_MAX_PACKET];
    dxl_result_t r = dxl_transaction(pkt, dxl_read(pkt, sizeof pkt, SERVO_ID, DXL_PRESENT_POSITION, 6), 6, SERVO_TIMEOUT_US);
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
    if (dxl_transaction(pkt, dxl_read(pkt, sizeof pkt, SERVO_ID, DXL_RETURN_DELAY, 1), 1, SERVO_BOOT_TIMEOUT_US) != DXL_OK || dxl.params[0] != SERVO_RETURN_DELAY)
        servo_write_u8(DXL_RETURN_DELAY, SERVO_RETURN_DELAY);
    servo_write_u16(DXL_MOVING_SPEED, 0);     /* no speed limit: the servo's PID alone */
    servo_write_u16(DXL_TORQUE_LIMIT, 1023);  /* full stall torque */
}

/* ------------------------------------------------------------------ setup / loop */
static uint32_t next_boot_id(void)
{
    uint32_t n = eeprom_read_dword((uint32_t *)BOOT_ID_EEPROM);
    n = (n == 0xFFFFFFFFUL) ? 1u : n + 1u; /* an erased EEPROM reads all ones */
    eeprom_update_dword((uint32_t *)BOOT_ID_EEPROM, n);
    return n * 2654435761UL; /* spread the counter over 32 bits (Knuth's multiplicative hash) */
}

#ifndef HP_WATCHDOG_TICKS
#define HP_WATCHDOG_TICKS 5 /* the release build's; a variant for a stand-in on a stalling host may widen it */
#endif

void setup()
{
    static const dev_config_t cfg = {2000, HP_WATCHDOG_TICKS, 1000, 4096, HP_PROTOCOL_VERSION};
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

    /* the device clock and the tick first: every timestamp below is on it */
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11); /* CTC, clk/8: 0.5 us per count */
    OCR1A = (uint16_t)(cfg.tick_us - 1u); /* half a tick: tick_us / 2 at 2 counts per us */
    TCNT1 = 0;
    TIMSK1 = _BV(OCIE1A);
    set_sleep_mode(SLEEP_MODE_IDLE);
    Serial.begin(1000000);
    Serial1.begin(500000);
    hp_decoder_init(&decoder, HP_PROTOCOL_VERSION);
    dev_init(&dev, &cfg, next_boot_id(), clock_us());
    servo_setup();
    servo_apply(); /* torque off, goal centred */


    dev_info(&dev, clock_us(), &m); /* unsolicited at boot: a new boot_id tells the host we rebooted */
    send(&m);
}

static void on_host_byte(uint8_t b)
{
    hp_msg_t in, reply;
    uint32_t version_rejects = decoder.stats.rej_version;
    if (hp_decoder_feed(&decoder, b, &in)) {
        if (dev_handle(&dev, &in, clock_us(), enc_read(), &reply)) send(&reply);
        servo_apply();
    } else if (decoder.stats.rej_version != version_rejects) {
        dev_version_mismatch(&dev, clock_us(), &reply);
        send(&reply);
    }
}

/* The tick: watchdog, telemetry (encoder now, servo as read 1 ms ago), then what the watchdog
 * changed goes to the servo (legs straight, torque off). */
static void on_tick(void)
{
    hp_msg_t m;
    uint32_t now = clock_us();
    int32_t raw = enc_read();
    dev_check_watchdog(&dev, now);
    dev_telemetry(&dev, now, raw, &servo, &m);
    send(&m);
    servo_apply();
}

/* Half a tick before the tick: Present Position, Speed, Load; a new servo fault is reported once. */
static void on_servo_read(void)
{
    static uint8_t fault_reported;
    hp_msg_t m;
    servo_read_state();
    if ((servo.error || !servo.answered) && !fault_reported) {
        dev_servo_fault(&dev, clock_us(), servo.answered ? servo.error : 0x100, &m);
        send(&m);
    }
    fault_reported = servo.error || !servo.answered;
}

void loop()
{
    uint8_t tick, read;
    /* the tick first: host bytes wait in the 64-byte receive buffer while it is served (a setpoint
     * is 21 bytes); draining them all first delayed ticks by up to 0.6 ms (seen in the emulator) */
    while (Serial.available() > 0 && !ticks_pending && !read_due) on_host_byte((uint8_t)Serial.read());
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        tick = ticks_pending;
        read = read_due;
        ticks_pending = 0;
        read_due = 0;
    }
    if (tick) on_tick(); /* a late tick is one tick: telemetry counts ticks served, not timer periods */
    if (read) on_servo_read();
    if (tick || read) return;
    /* Idle until the next interrupt (host byte, tick, encoder edge, timer0): nothing is lost, as
     * every event is an interrupt */
    IDLE_UNLESS(ticks_pending || read_due || Serial.available() > 0);
}
