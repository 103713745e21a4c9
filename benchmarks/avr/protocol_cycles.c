/* Cycle counts of hil/firmware/protocol.c on an ATmega2560, run in simavr (Timer1 at clk/1,
 * results printed on UART0). Built and run by benchmarks/bench_protocol_avr.py. The baseline
 * in the same run: avr-libc's hand-written CRC-16/CCITT (_crc_xmodem_update) over as many bytes
 * as a CRC-16 frame would cover. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <stdio.h>
#include <util/crc16.h>

#include "protocol.h"

static int uart_putchar(char c, FILE *s)
{
    (void)s;
    while (!(UCSR0A & (1 << UDRE0))) {}
    UDR0 = (uint8_t)c;
    return 0;
}

static FILE uart = FDEV_SETUP_STREAM(uart_putchar, NULL, _FDEV_SETUP_WRITE);
static hp_decoder_t dec;
static uint8_t buf[HP_MAX_WIRE];
static volatile uint32_t sink;

static void measure(const char *name, hp_msg_t *m)
{
    hp_msg_t got;
    uint16_t t0, t_enc, t_dec, t_crc32, t_crc16;
    size_t n, i, body = (size_t)(HP_HEADER_SIZE + hp_payload_size(m->type));
    uint16_t c16 = 0xFFFF;
    t0 = TCNT1; n = hp_encode(m, buf, sizeof buf); t_enc = TCNT1 - t0;
    t0 = TCNT1; for (i = 0; i < n; ++i) hp_decoder_feed(&dec, buf[i], &got); t_dec = TCNT1 - t0;
    t0 = TCNT1; sink = hp_crc32(buf, body); t_crc32 = TCNT1 - t0;
    t0 = TCNT1; for (i = 0; i < body; ++i) c16 = _crc_xmodem_update(c16, buf[i]); sink = c16; t_crc16 = TCNT1 - t0;
    printf("%s wire=%u encode=%u decode=%u crc32=%u crc16=%u ok=%lu\n", name, (unsigned)n, t_enc, t_dec, t_crc32, t_crc16,
           (unsigned long)dec.stats.frames_ok);
}

int main(void)
{
    hp_msg_t m = {0};
    UCSR0B = 1 << TXEN0;
    stdout = &uart;
    TCCR1B = 1;
    hp_decoder_init(&dec, HP_PROTOCOL_VERSION);
    m.version = HP_PROTOCOL_VERSION; m.seq = 1234; m.timestamp_us = 0x12345678UL;
    m.type = HP_TELEMETRY;
    m.u.telemetry.tick = 1000; m.u.telemetry.encoder = -1234; m.u.telemetry.servo_position = 600;
    m.u.telemetry.status = 0x36; m.u.telemetry.last_cmd_seq = 999; m.u.telemetry.last_cmd_age_us = 1500;
    measure("TELEMETRY", &m);
    m.type = HP_SETPOINT; m.u.setpoint.goal_position = 600; m.u.setpoint.answers_tick = 1000;
    measure("SETPOINT", &m);
    printf("done\n");
    while (!(UCSR0A & (1 << TXC0))) {} /* the last byte out */
    cli();
    sleep_enable();
    sleep_cpu(); /* simavr ends the simulation on sleep with interrupts off */
    for (;;) {}
}
