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
 * Per tick: the encoder count and its instant are latched in Timer1's interrupt; the watchdog is
 * checked and telemetry is sent as soon as the loop gets to it, even in the middle of a servo
 * transaction (the servo as read half a tick before: one READ of Present Position/Speed/Load,
 * 6 bytes). Host frames are decoded as their bytes arrive, also while the servo bus is busy; a
 * setpoint's goal is written to the servo as soon as the bus is free. */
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
/* Never written: what the SRAM held at power-up (or before a reset), mixed into boot_id */
static uint8_t boot_noise[128] __attribute__((section(".noinit")));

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
 * instead held telemetry back by the 0.45 ms read, one fifth of the host's reply window).
 * The tick's sample is taken here, in the interrupt: the encoder count and the instant it was
 * latched (Timer1's count beside it), so its timestamp is within the interrupt latency of the
 * match (a few us) whatever the loop was doing; sampled when the loop got to the tick, it moved
 * with the servo exchange or a host frame being decoded (up to 0.56 ms, seen in the emulator). */
typedef struct {
    uint32_t at_us;
    int32_t encoder;
} tick_sample_t;
static volatile uint8_t ticks_pending, read_due;
static volatile uint32_t timer_periods; /* Timer1 compare matches (half ticks) since setup */
static volatile tick_sample_t tick_sample;
ISR(TIMER1_COMPA_vect)
{
    uint32_t periods = ++timer_periods;
    if (periods & 1u) {
        read_due = 1;
        return;
    }
    tick_sample.encoder = enc_count; /* interrupts are off here: no edge splits the read */
    tick_sample.at_us = periods * 1000u + TCNT1 / 2u;
    ++ticks_pending;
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

/* ------------------------------------------------------------------ UART0: the host link, 1 Mbaud 8N1 */
/* A driver of its own instead of the core's Serial: Serial's write() and transmit interrupt cost
 * about 280 cycles a byte, 17.5 us against the 10 us a byte takes on the wire, so a 38-byte
 * telemetry frame took 0.9 ms to leave and the loop had little CPU left (seen in the emulator).
 * Here the interrupts only move a byte (about 50 cycles with entry and exit) and a frame is
 * queued with one copy. Ring indices are uint8_t: 256 bytes of transmit buffer wrap by
 * themselves, the receive buffer is 128 bytes (a setpoint is 21). */
static volatile uint8_t host_tx[256], host_rx[128];
static volatile uint8_t host_tx_head, host_tx_tail, host_rx_head, host_rx_tail;
static volatile uint16_t host_rx_lost; /* receive buffer full, or a framing error or overrun in UART0 */
static volatile uint8_t host_rx_skipping; /* the buffer was full: bytes are dropped (see below) */
#define HOST_RX_RESUME (HP_MAX_WIRE + 2u) /* free bytes at a 0x00 to take bytes again: a whole frame fits */

/* A full buffer drops whole frames, not single bytes: from the byte that found no room, every byte
 * up to a 0x00 that finds room for a whole frame behind it. Dropping bytes only as they found no
 * room, a host sending faster than the loop decodes (back-to-back setpoints at the line's rate)
 * had nearly every frame damaged (a burst of 200: 10 applied, the last one never); dropping to the
 * next 0x00 alone still cut the next frame, as the room freed meanwhile was less than one. */
ISR(USART0_RX_vect)
{
    uint8_t status = UCSR0A, b = UDR0, next = (uint8_t)((host_rx_head + 1u) & 127u);
    if (status & (_BV(FE0) | _BV(DOR0) | _BV(UPE0))) ++host_rx_lost; /* the byte before this one was lost (DOR0), or this one is bad */
    if (status & (_BV(FE0) | _BV(UPE0))) return;
    if ((host_rx_skipping && (b != 0 || ((uint8_t)(host_rx_tail - next) & 127u) < HOST_RX_RESUME)) || next == host_rx_tail) {
        ++host_rx_lost;
        host_rx_skipping = 1;
        return;
    }
    host_rx_skipping = 0; /* a delimiter with room behind it: it ends the cut frame (the decoder rejects that) */
    host_rx[host_rx_head] = b;
    host_rx_head = next;
}

ISR(USART0_UDRE_vect)
{
    UDR0 = host_tx[host_tx_tail++];
    if (host_tx_tail == host_tx_head) UCSR0B &= (uint8_t)~_BV(UDRIE0);
}

static void host_begin(void)
{
    UBRR0 = 1; /* 16 MHz / (8 * (1 + 1)) = 1 Mbaud, exact */
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

static uint8_t host_available(void) { return host_rx_head != host_rx_tail; }

static uint8_t host_read(void)
{
    uint8_t b = host_rx[host_rx_tail];
    host_rx_tail = (uint8_t)((host_rx_tail + 1u) & 127u);
    return b;
}

/* Queues n bytes; waits (interrupts on) only while the 256-byte buffer is full. */
static void host_write(const uint8_t *b, size_t n)
{
    while (n--) {
        uint8_t head = host_tx_head;
        while ((uint8_t)(head + 1u) == host_tx_tail) {
        }
        host_tx[head] = *b++;
        host_tx_head = (uint8_t)(head + 1u);
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { UCSR0B |= _BV(UDRIE0); }
    }
}

/* ------------------------------------------------------------------ host link */
static hp_decoder_t decoder;
static dev_t dev;
static uint8_t serving; /* setup done: serve() runs */

static void send(const hp_msg_t *m)
{
    uint8_t wire[HP_MAX_WIRE];
    size_t n = hp_encode(m, wire, sizeof wire);
    host_write(wire, n);
}

/* ------------------------------------------------------------------ Dynamixel, half-duplex */
static dxl_parser_t dxl;
static dev_servo_t servo = {0, DEV_SERVO_CENTER, 0, 0, 0};

static void serve(void);

/* UART1, 500 kbps 8N1, a driver of its own as UART0's: the packet is handed over whole and the
 * interrupts send it, so the end of the packet never depends on how fast the loop runs. The bus
 * turns to "receive" in the TX complete interrupt, right after the last stop bit: the UDRE
 * interrupt that puts the last byte in UDR1 clears TXC1 and enables it (TXC1 is set only when the
 * shift register has emptied with UDR1 empty, so it is the packet's end). Done by the loop after
 * Serial1.flush(), the switch was late for the servo's reply when a telemetry frame's and encoder
 * edges' interrupts came in between (bus contention, 2 replies in 1 s); done with interrupts held
 * off for the last byte time (<= 20 us), it delayed the tick's interrupt, and so its sample, by as
 * much; with the core's Serial1 and TXCIE1 enabled after write() returned, a loop starved by
 * interrupts wrote the packet slower than the bus sent it and the last TXC1 came before its
 * enable (bus contention again, seen in the emulator). The TX complete interrupt waits behind at
 * most the other handlers (about 10 us each), inside the servo's Return Delay Time (50 us). */
static volatile uint8_t bus_tx[DXL_MAX_PACKET], bus_rx[64];
static volatile uint8_t bus_tx_n, bus_tx_i, bus_rx_head, bus_rx_tail;
static volatile uint8_t bus_receiving = 1;

ISR(USART1_UDRE_vect)
{
    UDR1 = bus_tx[bus_tx_i++];
    if (bus_tx_i == bus_tx_n) {
        UCSR1A = (uint8_t)((UCSR1A & _BV(U2X1)) | _BV(TXC1)); /* TXC1 cleared: the next one is the packet's end */
        UCSR1B = (uint8_t)((UCSR1B & ~_BV(UDRIE1)) | _BV(TXCIE1));
    }
}

ISR(USART1_TX_vect)
{
    PORTA &= (uint8_t)~_BV(PA0); /* D22 low: receive */
    UCSR1B &= (uint8_t)~_BV(TXCIE1);
    bus_receiving = 1;
}

ISR(USART1_RX_vect)
{
    uint8_t status = UCSR1A, b = UDR1, next = (uint8_t)((bus_rx_head + 1u) & 63u);
    if (status & (_BV(FE1) | _BV(UPE1))) return; /* a bad byte: the status parser resyncs */
    if (next == bus_rx_tail) return;
    bus_rx[bus_rx_head] = b;
    bus_rx_head = next;
}

static void bus_begin(void)
{
    UBRR1 = 3; /* 16 MHz / (8 * (3 + 1)) = 500 kbps, exact */
    UCSR1A = _BV(U2X1);
    UCSR1C = _BV(UCSZ11) | _BV(UCSZ10); /* 8N1 */
    UCSR1B = _BV(RXEN1) | _BV(TXEN1) | _BV(RXCIE1);
}

static int bus_read(void)
{
    uint8_t b;
    if (bus_rx_head == bus_rx_tail) return -1;
    b = bus_rx[bus_rx_tail];
    bus_rx_tail = (uint8_t)((bus_rx_tail + 1u) & 63u);
    return b;
}

/* Sends an instruction and waits for its status (n_params data bytes), serving the tick's
 * telemetry and host frames meanwhile (serve()): neither waits for the bus. timeout_us runs from
 * the end of the instruction. */
static dxl_result_t dxl_transaction(const uint8_t *pkt, size_t n, uint8_t n_params, uint16_t timeout_us)
{
    uint8_t i;
    bus_rx_tail = bus_rx_head; /* stale bytes out */
    for (i = 0; i < n; ++i) bus_tx[i] = pkt[i];
    bus_tx_n = (uint8_t)n;
    bus_tx_i = 0;
    bus_receiving = 0;
    PORTA |= _BV(PA0); /* D22 high: transmit */
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { UCSR1B |= _BV(UDRIE1); }
    /* Bounded: a TXC1 that never came would hang the device (seen once in 3 runs of hil_emulated
     * under simavr, when the loop waited for it); then the bus turns to receive anyway. */
    alarm_in((uint16_t)(n * 20u + 100u));
    while (!bus_receiving && !alarm_fired) {
        serve();
        IDLE_UNLESS(bus_receiving || alarm_fired || ticks_pending || host_available());
    }
    if (!bus_receiving) {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
        {
            UCSR1B &= (uint8_t)~(_BV(TXCIE1) | _BV(UDRIE1));
            PORTA &= (uint8_t)~_BV(PA0);
            bus_receiving = 1;
        }
    }
    dxl_parser_reset(&dxl);
    alarm_in(timeout_us);
    for (;;) {
        int c = bus_read();
        if (c >= 0) {
            int r = dxl_parser_feed(&dxl, (uint8_t)c);
            if (r == DXL_MORE) continue;
            alarm_cancel();
            return r == DXL_STATUS ? dxl_check_status(&dxl, SERVO_ID, n_params) : DXL_CORRUPT;
        }
        if (alarm_fired) return DXL_TIMEOUT;
        serve();
        IDLE_UNLESS(bus_rx_head != bus_rx_tail || alarm_fired || ticks_pending || host_available());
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
/* A boot counter in EEPROM (a new value at every boot of one board, spread over 32 bits by Knuth's
 * multiplicative hash) mixed with the CRC-32 of uninitialised SRAM: the counter alone repeats when
 * the EEPROM is erased (reflashing with EESAVE clear, and every fresh emulator process, whose EEPROM
 * starts erased); SRAM's power-up content differs between boots and boards (the emulator fills it
 * from /dev/urandom, hil/emulator/harness.c). */
static uint32_t next_boot_id(void)
{
    uint32_t n = eeprom_read_dword((uint32_t *)BOOT_ID_EEPROM);
    n = (n == 0xFFFFFFFFUL) ? 1u : n + 1u; /* an erased EEPROM reads all ones */
    eeprom_update_dword((uint32_t *)BOOT_ID_EEPROM, n);
    return (n * 2654435761UL) ^ hp_crc32(boot_noise, sizeof boot_noise);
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
    host_begin();
    bus_begin();
    hp_decoder_init(&decoder, HP_PROTOCOL_VERSION);
    dev_init(&dev, &cfg, next_boot_id(), clock_us());
    servo_setup();
    servo_apply(); /* torque off, goal centred */
    dev_info(&dev, clock_us(), 0, &m); /* unsolicited at boot: a new boot_id tells the host we rebooted */
    send(&m);
    serving = 1;
}

static void on_host_byte(uint8_t b)
{
    hp_msg_t in, reply;
    uint32_t version_rejects = decoder.stats.rej_version;
    if (hp_decoder_feed(&decoder, b, &in)) {
        if (dev_handle(&dev, &in, clock_us(), enc_read(), &reply)) send(&reply);
    } else if (decoder.stats.rej_version != version_rejects) {
        dev_version_mismatch(&dev, clock_us(), decoder.last_foreign_type, decoder.last_foreign_seq, &reply);
        send(&reply);
    }
}

/* The tick: watchdog and telemetry at the sample instant (the encoder as latched at the match,
 * the servo as read half a tick before). What the watchdog changed goes to the servo from the
 * loop (legs straight, torque off). */
static void on_tick(void)
{
    hp_msg_t m;
    tick_sample_t s;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        s.at_us = tick_sample.at_us;
        s.encoder = tick_sample.encoder;
    }
    dev_check_watchdog(&dev, s.at_us);
    dev_telemetry(&dev, s.at_us, s.encoder, &servo, &m);
    send(&m);
}

/* Everything that does not need the servo bus: the tick's telemetry first, then host frames as
 * their bytes arrive (what they change is marked in dev.servo_dirty for the loop). Called from the
 * loop and from the waits of a servo transaction, so a setpoint is decoded, and the tick's
 * telemetry sent, while the bus is busy: decoded only after the half tick's read, setpoints
 * reached the servo 1.8 ms after the telemetry (seen in the emulator). */
static void serve(void)
{
    uint8_t tick;
    if (!serving) return; /* setup: the boot INFO goes first */
    for (;;) {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
        {
            tick = ticks_pending;
            ticks_pending = 0;
        }
        if (tick) on_tick(); /* a late tick is one tick: telemetry counts ticks served, not timer periods */
        if (!host_available()) return;
        on_host_byte(host_read());
    }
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

/* The servo bus, one transaction at a time: a new goal (or torque) as soon as the bus is free,
 * then the half tick's read. */
void loop()
{
    uint8_t read;
    serve();
    if (dev.servo_dirty) {
        servo_apply();
        return;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        read = read_due;
        read_due = 0;
    }
    if (read) {
        on_servo_read();
        return;
    }
    /* Idle until the next interrupt (host byte, tick, encoder edge, timer0): nothing is lost, as
     * every event is an interrupt */
    IDLE_UNLESS(ticks_pending || read_due || host_available());
}
