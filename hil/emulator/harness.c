/* Firmware in the loop: the bench firmware's ELF on an emulated ATmega2560 (simavr, 16 MHz), with
 * the bench around it emulated at the pins:
 *   UART0  <-> a pseudo-terminal (raw): the host opens it exactly like /dev/ttyACM0; wire faults
 *              (drop, corrupt, stall) are injected here, frame by frame;
 *   PE4/PE5 (D2/D3, INT4/INT5)  quadrature A/B edges at the emulated times the bar angle crosses
 *              each count (linear interpolation inside a plant step);
 *   UART1 + PA0 (D22)  an emulated Dynamixel RX-24F (servo.c) on a half-duplex bus: it answers
 *              after its Return Delay Time, byte by byte at 500 kbps, and flags bus contention when
 *              the direction pin says "transmit" while it talks (or the firmware talks into a bus
 *              it set to "receive");
 *   plant  Acrobot.fmu + ServoPID.fmu through FMI 2.0 (fmu.c) at the inner step (0.5 ms) of
 *              emulated time; the PID's torque only while Torque Enable is 1.
 * Single-threaded (libsimavr is not thread-safe). Paced to real time by comparing emulated cycles
 * with CLOCK_MONOTONIC; a 100 us no-op-ish cycle timer polls the pty and throttles, which also keeps
 * host input timely. Prints the pty path on stdout's first line; logs (emulated time first) to
 * stderr; a final STATS line is JSON (with --profile, a PROFILE line of JSON before it). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>
#include <sim_io.h>
#include <sim_time.h>
#include <avr_ioport.h>
#include <avr_uart.h>

#include "fmu.h"
#include "servo.h"

#define F_CPU 16000000u
#define POLL_US 100u
#define SERVO_ID 1
#define SERVO_CENTER 512
#define SERVO_DEG_PER_COUNT (300.0 / 1023.0)
#define SERVO_TAU_MAX 2.6 /* ServoPID's default tau_max: Present Load 1023 */
#define DXL_SPEED_UNIT (0.111 * 2.0 * M_PI / 60.0) /* rad/s per Present Speed unit */
#define EDGE_MIN_GAP_US 10.0 /* the fastest edge rate the emulated encoder produces */
#define EDGE_RING 4096
/* Lifting the bar to its start angle by hand: one count per 100 us (15 rad/s at 4096 counts per
 * revolution, a brisk swing). Edges every 20 us (50 kHz) made the firmware miss host frames. */
#define LIFT_EDGE_US 100
#define QUEUE 16384
/* --profile: the CPU's pc every PROFILE_CYCLES cycles. A prime, so the samples do not lock onto the
 * firmware's own periods (the 2 ms tick is 32000 cycles, the 0.5 ms plant step 8000); 97 cycles is
 * 6 us, 330 samples per tick. */
#define PROFILE_CYCLES 97u
#define FLASH_WORDS (256u * 1024u / 2u)

/* ------------------------------------------------------------------ settings */
static struct {
    const char *firmware, *link;
    const char *plant_dir, *plant_id, *plant_guid, *servo_dir, *servo_id, *servo_guid;
    unsigned plant_vr[5]; /* q_u, q_a, dq_u, dq_a, tau */
    unsigned servo_vr[4]; /* q_ref, q_meas, tau, tau_max */
    unsigned set_vr[32], servo_set_vr[8];
    double set_val[32], servo_set_val[8];
    int n_set, n_servo_set;
    double inner_step, duration, lift_at;
    int encoder_cpr, throttle, hold;
    unsigned seed;
    double rx_drop, rx_corrupt, tx_drop, tx_corrupt;
    double stall_after, disconnect_after, reboot_after, servo_silent_after, servo_error_after;
    int servo_error_bits, realtime_priority, log_frames, log_uart, profile;
    struct { double at; uint8_t bytes[256]; size_t n; } inject[8]; /* --inject AT:HEX */
    int n_inject;
} cfg = {.realtime_priority = 10, .inner_step = 0.0005, .lift_at = 0.02, .encoder_cpr = 4096, .throttle = 1, .hold = 1, .seed = 1,
         .stall_after = -1, .disconnect_after = -1, .reboot_after = -1,
         .servo_silent_after = -1, .servo_error_after = -1, .servo_error_bits = 0x20};

/* ------------------------------------------------------------------ state */
static avr_t *avr;
static volatile sig_atomic_t running = 1;
static const char *exit_reason = "stopped";
static double wall0;
static uint64_t cycle_base; /* emulated cycles before the last reset (simavr restarts avr->cycle) */

static int pty_master = -1, pty_slave = -1;
static char pty_path[128];

/* host -> device */
static uint8_t h2d_frame[512];
static size_t h2d_n;
static uint8_t h2d_q[QUEUE];
static size_t h2d_head, h2d_tail;
static struct { size_t end, n; int corrupted; } h2d_rec[QUEUE / 2]; /* the queued frames: where each ends */
static size_t h2d_rec_head, h2d_rec_tail, h2d_rec_last; /* h2d_rec_last: where the byte on the line was queued */
/* device -> host */
static uint8_t d2h_frame[512];
static size_t d2h_n;
static int stalled;

static struct {
    uint64_t h2d_frames, h2d_dropped, h2d_corrupted, h2d_overflow, h2d_overrun, h2d_bytes, d2h_frames, d2h_dropped, d2h_corrupted, d2h_bytes, d2h_overflow;
    uint64_t bus_contention, tx_into_receive, servo_replies, servo_silenced, edges, edges_late;
    double lag_max_us, lag_sum_us;
    uint64_t lag_n, lag_hist[1001]; /* 100 us bins, last bin = 100 ms or more */
    double wall_s, emu_s, slipped_us;
    uint64_t slips;
} st;

static emu_servo_t servo;
static int dir_tx;             /* PA0: 1 = the firmware drives the bus (74LS241 TX side enabled) */
static uint8_t reply[64];
static int reply_len, reply_i;
static int reply_pending;

static emu_fmu_t plant, pid;
static int fmus_loaded;
static double t_plant, q_u, q_a, dq_u, dq_a, tau;
static int released;           /* the bar is held by hand until the servo's torque first comes on */
static double t_release = -1;  /* emulated time of the first Torque Enable = 1: fault times count from here */
static uint16_t last_goal = SERVO_CENTER, last_torque_limit = 1023;
static int last_torque_enable;

/* encoder */
static struct { uint64_t when; int8_t dir; } edges[EDGE_RING];
static size_t edge_head, edge_tail;
static int edge_timer_armed;
/* the count the A/B lines show; it starts at 2 (A and B high), the state the firmware's pull-ups
 * give the pins before the emulator drives them (starting at 0 lost the first two edges: simavr
 * reported the pulled-up level, and the firmware read a backward step first) */
static int64_t enc_count = 2;
static double enc_x;      /* the bar angle in counts (continuous) at the last plant step */
static int lifted;
static uint64_t lift_end; /* emulated cycle of the lift's last edge */

static double rng_uniform(void) { return (double)rand() / ((double)RAND_MAX + 1.0); }

static uint64_t now_cycles(void) { return cycle_base + avr->cycle; }
static double emu_time(void) { return (double)now_cycles() / F_CPU; }

static void logf_(const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "t=%.6f ", emu_time());
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static double mono(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static int due(double after) { return after >= 0 && t_release >= 0 && emu_time() - t_release >= after; }

/* ------------------------------------------------------------------ pty */
static int open_pty(void)
{
    struct termios tio;
    pty_master = posix_openpt(O_RDWR | O_NOCTTY);
    if (pty_master < 0 || grantpt(pty_master) || unlockpt(pty_master)) return -1;
    snprintf(pty_path, sizeof pty_path, "%s", ptsname(pty_master));
    pty_slave = open(pty_path, O_RDWR | O_NOCTTY); /* held open: the master never sees EIO between host connections */
    if (pty_slave < 0) return -1;
    tcgetattr(pty_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(pty_slave, TCSANOW, &tio);
    tcgetattr(pty_master, &tio);
    cfmakeraw(&tio);
    tcsetattr(pty_master, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    if (cfg.link) {
        unlink(cfg.link);
        if (symlink(pty_path, cfg.link)) fprintf(stderr, "emulator: cannot make the link %s: %s\n", cfg.link, strerror(errno));
    }
    return 0;
}

/* ------------------------------------------------------------------ UART0: host link */
/* Host bytes reach UART0 at their wire time, in emulated time: a byte the pty gives at t starts
 * on the line at t (or when the line is free) and is received one byte time later (10 bit times
 * at 8N1: 10 us at 1 Mbaud, from the baud the firmware configured), back to back within a burst.
 * The ATmega's receiver holds 2 bytes (UDR's FIFO) and one more in its shift register; a byte
 * that finds all three taken is an overrun, as on the hardware: the waiting byte is lost, DOR is
 * set, and the STATS count it. RXC is raised when the byte's stop bit ends (simavr alone raises
 * it one byte time after a byte enters an empty FIFO, and no faster than one byte time apart:
 * host bytes entered at about half the wire rate). A frame is logged when its last byte is
 * received: the earliest the firmware can decode it. */
static avr_uart_t *uart0, *uart1;

static avr_uart_t *find_uart(char name)
{
    avr_io_t *io;
    for (io = avr->io_port; io; io = io->next)
        if (strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == name) return (avr_uart_t *)io;
    return NULL;
}

/* One byte's time on the line from the UART's registers: start + data + parity + stop bits
 * (simavr counts a parity bit always: 11 bit times at 8N1). Set on simavr's UART too, so that
 * device bytes leave at their wire time. */
static avr_cycle_count_t wire_cycles(avr_uart_t *u)
{
    static const int databits[] = {5, 6, 7, 8, 8, 8, 8, 9};
    uint32_t ubrr = avr->data[u->ubrrl.reg] | ((uint32_t)(avr->data[u->ubrrh.reg] & 0x0F) << 8);
    uint32_t per_bit = (ubrr + 1) * (avr_regbit_get(avr, u->u2x) ? 8u : 16u);
    int db = databits[avr_regbit_get(avr, u->ucsz) | (avr_regbit_get(avr, u->ucsz2) << 2)];
    int parity = (avr->data[u->r_ucsrc] >> 4) & 3 ? 1 : 0; /* UPMn1:0 */
    avr_cycle_count_t c = per_bit * (avr_cycle_count_t)(1 + db + parity + 1 + avr_regbit_get(avr, u->usbs));
    u->cycles_per_byte = c;
    return c;
}

static int h2d_line_busy;      /* a byte is on the line: uart0_byte_timer fires at its stop bit */
static int h2d_shift = -1;     /* a received byte waiting in the shift register (UDR's FIFO full) */
static uint8_t h2d_on_line;

/* Bytes in UDR's FIFO (avr_uart.h declares the FIFO but defines none of its accessors). */
static size_t uart_fifo_used(avr_uart_t *u) { return (size_t)((u->input.write + uart_fifo_fifo_size - u->input.read) & (uart_fifo_fifo_size - 1)); }

/* A byte written into an idle transmitter leaves one byte time later. simavr's transmitter holds
 * one byte, and its transmit pump ticks every byte time with a phase of its own while UDRIE is on
 * (it raises UDRE at each tick): a stream the UDRE interrupt refills goes out at one byte time a
 * byte, as the ATmega's double buffer sends it, but a byte written into an idle transmitter
 * completed at the pump's next tick, 0 to 1 byte time after the write. A byte the firmware's UDRE
 * interrupt wrote a byte time late could then complete before that interrupt's next instruction,
 * whose clearing of TXC1 erased the packet's end (the bus stayed at transmit, about once in 2000
 * servo transactions). So a write more than 1.5 byte times after the one before re-phases the
 * pump to complete one byte time after it. The pump is static in libsimavr: its address is learnt
 * as this UART's cycle timer while nothing is being received. */
static avr_cycle_timer_t tx_pump[2];
static uint64_t tx_last_write[2];

static void tx_at_wire_time(avr_uart_t *u)
{
    int i = u->name - '0';
    uint64_t now = now_cycles(), byte = wire_cycles(u), last = tx_last_write[i];
    avr_cycle_timer_slot_p t;
    tx_last_write[i] = now;
    if (u->tx_cnt != 0 || now - last <= byte + byte / 2) return; /* following a byte in flight: simavr's timing holds */
    for (t = avr->cycle_timers.timer; t; t = t->next)
        if (t->param == u && (tx_pump[i] ? t->timer == tx_pump[i] : uart_fifo_used(u) == 0)) {
            tx_pump[i] = t->timer;
            avr_cycle_timer_cancel(avr, tx_pump[i], u);
            avr_cycle_timer_register(avr, (avr_cycle_count_t)byte, tx_pump[i], u); /* udr_write then sees it running */
            return;
        }
}

/* A received byte into UDR's FIFO, RXC raised now (see above). */
static void uart_receive(avr_uart_t *u, uint8_t b)
{
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(u->name), UART_IRQ_INPUT), b);
    u->rxc_raise_time = 0; /* simavr's own pacing off: the line paces */
    avr_raise_interrupt(avr, &u->rxc);
    if (cfg.log_uart && u == uart0) logf_("UART0 byte 0x%02x received", b);
}

static avr_cycle_count_t uart0_byte_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    if (h2d_shift >= 0) { /* the byte before still waits for room (no read since): lost (overrun) */
        ++st.h2d_overrun;
        avr_regbit_setto(a, uart0->dor, 1);
        if (cfg.log_uart || st.h2d_overrun <= 20) logf_("UART0 overrun: host byte 0x%02x lost (UDR0's 2-byte FIFO full)", h2d_shift);
        h2d_shift = -1;
    }
    if (uart_fifo_used(uart0) < 2) uart_receive(uart0, h2d_on_line);
    else h2d_shift = h2d_on_line;
    if (h2d_rec_head != h2d_rec_tail && h2d_rec[h2d_rec_head].end == h2d_rec_last) {
        if (cfg.log_frames)
            logf_("HOST frame of %zu bytes wall %.6f%s", h2d_rec[h2d_rec_head].n, mono() - wall0, h2d_rec[h2d_rec_head].corrupted ? " corrupted" : "");
        h2d_rec_head = (h2d_rec_head + 1) % (QUEUE / 2);
    }
    if (h2d_head == h2d_tail) {
        h2d_line_busy = 0;
        return 0;
    }
    h2d_rec_last = h2d_head; /* the next byte follows back to back */
    h2d_on_line = h2d_q[h2d_head];
    h2d_head = (h2d_head + 1) % QUEUE;
    return when + wire_cycles(uart0);
}

/* The next queued byte onto an idle line: its start bit now. */
static void h2d_start_byte(avr_t *a)
{
    if (h2d_line_busy || h2d_head == h2d_tail) return;
    h2d_rec_last = h2d_head;
    h2d_on_line = h2d_q[h2d_head];
    h2d_head = (h2d_head + 1) % QUEUE;
    h2d_line_busy = 1;
    avr_cycle_timer_register(a, wire_cycles(uart0), uart0_byte_timer, 0);
}

/* simavr's read of UDR0, then what the hardware does at that read: the byte waiting in the shift
 * register moves into the FIFO. */
static avr_io_read_t udr0_read_simavr;

static uint8_t udr0_read(avr_t *a, avr_io_addr_t addr, void *param)
{
    uint8_t v = udr0_read_simavr(a, addr, param);
    if (h2d_shift >= 0 && uart_fifo_used(uart0) < 2) {
        uart_receive(uart0, (uint8_t)h2d_shift);
        h2d_shift = -1;
    }
    return v;
}

static void hook_udr0_read(void)
{
    avr_io_addr_t io = AVR_DATA_TO_IO(uart0->r_udr);
    udr0_read_simavr = avr->io[io].r.c;
    avr->io[io].r.c = udr0_read;
}

static void uart0_push(void) { h2d_start_byte(avr); }

/* Logged with --log-uart: the firmware's receive interrupt starting, to compare with the byte's
 * "received" line (tests/test_emulator.py). */
static void uart0_rx_isr_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    if (value) logf_("UART0 receive interrupt");
}

static void h2d_bytes_in(const uint8_t *buf, size_t n);

static avr_cycle_count_t inject_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    int i = (int)(intptr_t)param;
    (void)a; (void)when;
    logf_("INJECT %zu bytes onto UART0's line", cfg.inject[i].n);
    h2d_bytes_in(cfg.inject[i].bytes, cfg.inject[i].n);
    return 0;
}

/* A whole frame or nothing: a frame cut short would run into the next one at the decoder. */
static int queue_h2d(const uint8_t *b, size_t n)
{
    size_t i, used = (h2d_tail + QUEUE - h2d_head) % QUEUE;
    if (used + n >= QUEUE) return 0; /* a host flooding a stalled device: the frame is lost, as in a full buffer */
    for (i = 0; i < n; ++i) {
        h2d_q[h2d_tail] = b[i];
        h2d_tail = (h2d_tail + 1) % QUEUE;
    }
    return 1;
}

/* A frame (bytes up to and including a 0x00 delimiter) from the host, with the wire's faults. It is
 * logged when its last byte enters UART0 (uart0_byte_timer), not when the pty gave it: a burst of
 * frames reaches the firmware at line rate (a host that answered 51 telemetries at once: its last
 * setpoint reached the firmware 11 ms after the pty gave it, and the firmware's timers run from
 * there). A dropped frame is logged on arrival, as it never enters. */
static void h2d_frame_done(void)
{
    int corrupted = 0;
    if (h2d_n > 1) {
        ++st.h2d_frames;
        if (cfg.rx_drop > 0 && rng_uniform() < cfg.rx_drop) {
            ++st.h2d_dropped;
            if (cfg.log_frames) logf_("HOST frame of %zu bytes wall %.6f dropped", h2d_n, mono() - wall0);
            h2d_n = 0;
            return;
        }
        if (cfg.rx_corrupt > 0 && rng_uniform() < cfg.rx_corrupt) {
            size_t i = (size_t)(rng_uniform() * (h2d_n - 1)); /* not the delimiter */
            h2d_frame[i] = (uint8_t)(h2d_frame[i] ^ (1u << (rand() % 8)));
            if (h2d_frame[i] == 0) h2d_frame[i] = 0x55; /* a new delimiter would split it: a wrong byte instead */
            ++st.h2d_corrupted;
            corrupted = 1;
        }
    }
    if (!queue_h2d(h2d_frame, h2d_n)) {
        ++st.h2d_overflow;
        if (cfg.log_frames && h2d_n > 1) logf_("HOST frame of %zu bytes wall %.6f lost (queue full)", h2d_n, mono() - wall0);
    } else if (h2d_n > 1) {
        h2d_rec[h2d_rec_tail].end = (h2d_tail + QUEUE - 1) % QUEUE;
        h2d_rec[h2d_rec_tail].n = h2d_n;
        h2d_rec[h2d_rec_tail].corrupted = corrupted;
        h2d_rec_tail = (h2d_rec_tail + 1) % (QUEUE / 2); /* a frame of 2 bytes or more: never more than QUEUE / 2 of them */
    }
    h2d_n = 0;
}

/* Once: a disconnect fault closes the pty at once, as a pulled cable, before the stats are
 * written (the virtual bench logged its stats first once, for 18 ms: a silent link to the host,
 * not a closed port). Reads and writes after it fail with EBADF, which both already survive. */
static void close_pty(void)
{
    if (cfg.link) unlink(cfg.link);
    if (pty_master >= 0) close(pty_master);
    if (pty_slave >= 0) close(pty_slave);
    pty_master = pty_slave = -1;
}

static void h2d_bytes_in(const uint8_t *buf, size_t n)
{
    size_t i;
    st.h2d_bytes += (uint64_t)n;
    for (i = 0; i < n; ++i) {
        if (h2d_n < sizeof h2d_frame) h2d_frame[h2d_n++] = buf[i];
        if (buf[i] == 0 || h2d_n == sizeof h2d_frame) h2d_frame_done();
    }
    uart0_push();
}

static void pty_read(void)
{
    uint8_t buf[1024];
    ssize_t n;
    while ((n = read(pty_master, buf, sizeof buf)) > 0) h2d_bytes_in(buf, (size_t)n);
}

static void d2h_write(const uint8_t *b, size_t n)
{
    ssize_t w = write(pty_master, b, n);
    if (w < (ssize_t)n) ++st.d2h_overflow; /* nobody reading and the pty buffer full: bytes lost, as on a USB port with no host */
}

/* A device frame goes to the pty when its last byte's stop bit has left: simavr reports a byte
 * when the firmware writes UDR0, one byte time before (its transmitter holds one byte, whose
 * time runs from there). */
static uint8_t d2h_out[sizeof d2h_frame];
static size_t d2h_out_n;
static const char *d2h_out_fate = "";

static avr_cycle_count_t d2h_frame_left(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a; (void)when; (void)param;
    if (cfg.log_frames && d2h_out_n > 1) logf_("DEVICE frame of %zu bytes wall %.6f%s", d2h_out_n, mono() - wall0, d2h_out_fate);
    /* stalled: nothing at all (a lone leading delimiter leaked, one 0x00 per frame, and kept a host's silence timer from running out) */
    if (!stalled && (!*d2h_out_fate || strcmp(d2h_out_fate, " corrupted") == 0)) d2h_write(d2h_out, d2h_out_n);
    d2h_out_n = 0;
    return 0;
}

static void uart0_out_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    const char *fate = "";
    (void)irq; (void)param;
    tx_at_wire_time(uart0);
    ++st.d2h_bytes;
    if (d2h_n < sizeof d2h_frame) d2h_frame[d2h_n++] = (uint8_t)value;
    if ((uint8_t)value != 0 && d2h_n < sizeof d2h_frame) return;
    if (d2h_n > 1) {
        ++st.d2h_frames;
        if (stalled || (cfg.tx_drop > 0 && rng_uniform() < cfg.tx_drop)) {
            ++st.d2h_dropped;
            fate = " dropped";
        } else if (cfg.tx_corrupt > 0 && rng_uniform() < cfg.tx_corrupt) {
            size_t i = (size_t)(rng_uniform() * (d2h_n - 1));
            d2h_frame[i] = (uint8_t)(d2h_frame[i] ^ (1u << (rand() % 8)));
            if (d2h_frame[i] == 0) d2h_frame[i] = 0x55;
            ++st.d2h_corrupted;
            fate = " corrupted";
        }
    }
    if (d2h_out_n) { /* not expected: a frame's last byte leaves before the next frame's ends */
        avr_cycle_timer_cancel(avr, d2h_frame_left, 0);
        d2h_frame_left(avr, 0, 0);
    }
    memcpy(d2h_out, d2h_frame, d2h_n);
    d2h_out_n = d2h_n;
    d2h_out_fate = fate;
    avr_cycle_timer_register(avr, wire_cycles(uart0), d2h_frame_left, 0);
    d2h_n = 0;
}

/* ------------------------------------------------------------------ UART1: the Dynamixel bus */
static void dir_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    dir_tx = value != 0;
}

static avr_cycle_count_t servo_byte_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a; (void)param;
    if (reply_i >= reply_len) {
        reply_pending = 0;
        return 0;
    }
    if (dir_tx) {
        /* the firmware still drives the bus while the servo answers: both outputs fight, the byte is lost */
        if (st.bus_contention++ < 20) logf_("BUS contention: the servo answers (byte %d of %d) while the direction pin (D22) says transmit", reply_i + 1, reply_len);
    } else {
        uart_receive(uart1, reply[reply_i]);
    }
    ++reply_i;
    return when + wire_cycles(uart1);
}

static void log_servo_write(void)
{
    uint8_t a = servo.wrote_addr;
    uint16_t goal = emu_servo_u16(&servo, 30), limit = emu_servo_u16(&servo, 34);
    int torque = servo.table[24];
    if (a <= 24 && a + servo.wrote_len > 24 && torque != last_torque_enable) {
        logf_("SERVO Torque Enable %d", torque);
        if (torque && t_release < 0) {
            t_release = emu_time();
            released = 1;
            logf_("RELEASE: torque on, the bar is let go (fault times count from here)");
        }
    }
    if (a <= 31 && a + servo.wrote_len > 30 && goal != last_goal) logf_("SERVO Goal Position %u", goal);
    if (a <= 35 && a + servo.wrote_len > 34 && limit != last_torque_limit && fmus_loaded) {
        emu_fmu_set_real(&pid, cfg.servo_vr[3], SERVO_TAU_MAX * limit / 1023.0);
        logf_("SERVO Torque Limit %u", limit);
    }
    if (a < 24 || a > 35) logf_("SERVO %s (%u) = %u", emu_servo_register_name(a), a, servo.table[a]);
    last_goal = goal;
    last_torque_limit = limit;
    last_torque_enable = torque;
}

static void uart1_out_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    uint32_t writes = servo.writes;
    int r;
    (void)irq; (void)param;
    tx_at_wire_time(uart1);
    if (!dir_tx) {
        /* the 74LS241's transmit side is disabled: the byte never reaches the servo */
        if (st.tx_into_receive++ < 20) logf_("BUS fault: the firmware transmits with the direction pin (D22) at receive");
        return;
    }
    if (reply_pending && st.bus_contention++ < 20) logf_("BUS contention: the firmware transmits while the servo answers");
    r = emu_servo_rx(&servo, (uint8_t)value);
    if (servo.writes != writes) log_servo_write();
    if (r == 1 && !reply_pending) {
        /* the packet's last byte ends one byte time after simavr reports it; then the Return Delay
         * Time, and the reply's first byte is received one byte time after it starts */
        memcpy(reply, servo.reply, servo.reply_len);
        reply_len = servo.reply_len;
        reply_i = 0;
        reply_pending = 1;
        ++st.servo_replies;
        avr_cycle_timer_register(avr, 2 * wire_cycles(uart1) + avr_usec_to_cycles(avr, (uint32_t)emu_servo_return_delay_us(&servo)), servo_byte_timer, 0);
    } else if (r == 2 && servo.silent) {
        ++st.servo_silenced;
    }
    if (servo.table[24] != last_torque_enable) log_servo_write(); /* alarm shutdown */
}

/* ------------------------------------------------------------------ the encoder */
static const uint8_t GRAY[4] = {0, 1, 3, 2}; /* state = A | B << 1; A leads B counting up */

static void enc_pins(void)
{
    uint8_t s = GRAY[enc_count & 3];
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 4), s & 1);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 5), (s >> 1) & 1);
}

static avr_cycle_count_t edge_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    uint64_t gap = avr_usec_to_cycles(a, (uint32_t)EDGE_MIN_GAP_US);
    (void)param;
    (void)when;
    if (edge_head == edge_tail) {
        edge_timer_armed = 0;
        return 0;
    }
    enc_count += edges[edge_head].dir;
    edge_head = (edge_head + 1) % EDGE_RING;
    enc_pins();
    ++st.edges;
    if (edge_head == edge_tail) {
        edge_timer_armed = 0;
        return 0;
    }
    {
        uint64_t next = edges[edge_head].when, now = now_cycles(), earliest = now + gap;
        if (next < earliest) {
            if (next + gap < now) ++st.edges_late;
            next = earliest;
        }
        return (avr_cycle_count_t)(next - cycle_base);
    }
}

static void edge_push(uint64_t when, int dir)
{
    size_t next = (edge_tail + 1) % EDGE_RING;
    if (next == edge_head) return;
    edges[edge_tail].when = when;
    edges[edge_tail].dir = (int8_t)dir;
    edge_tail = next;
    if (!edge_timer_armed) {
        uint64_t now = now_cycles();
        edge_timer_armed = 1;
        avr_cycle_timer_register(avr, when > now ? when - now : 1, edge_timer, 0);
    }
}

/* The edges of a move from x0 to x1 counts over [c0, c1] cycles: one at each half-count crossing
 * (the count is the nearest integer), at its linearly interpolated time. */
static void enc_move(double x0, double x1, uint64_t c0, uint64_t c1)
{
    long k, n0 = lround(x0), n1 = lround(x1);
    if (n1 == n0) return;
    for (k = n0; k != n1; k += (n1 > n0 ? 1 : -1)) {
        double xb = n1 > n0 ? k + 0.5 : k - 0.5, f = (xb - x0) / (x1 - x0);
        if (f < 0) f = 0;
        if (f > 1) f = 1;
        edge_push(c0 + (uint64_t)(f * (double)(c1 - c0)), n1 > n0 ? 1 : -1);
    }
}

static double counts_of(double angle) { return angle * cfg.encoder_cpr / (2.0 * M_PI); }

/* ------------------------------------------------------------------ plant + servo PID */
static int servo_counts(double q) { long c = lround(SERVO_CENTER + q * 180.0 / M_PI / SERVO_DEG_PER_COUNT); return c < 0 ? 0 : c > 1023 ? 1023 : (int)c; }
static int clamp1023(double v) { long c = lround(v); return c < -1023 ? -1023 : c > 1023 ? 1023 : (int)c; }

static void sensors(void)
{
    emu_servo_set_present(&servo, (uint16_t)servo_counts(q_a), clamp1023(dq_a / DXL_SPEED_UNIT), clamp1023(tau / SERVO_TAU_MAX * 1023.0), fabs(dq_a) > 0.01);
}

static avr_cycle_count_t plant_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    double h = cfg.inner_step;
    uint64_t c0 = now_cycles(), step = avr_usec_to_cycles(a, (uint32_t)lround(h * 1e6));
    (void)param;
    if (!lifted && emu_time() >= cfg.lift_at) {
        /* powered on hanging at rest (count 0), then lifted by hand to the start angle */
        long k, n = lround(enc_x);
        uint64_t gap = avr_usec_to_cycles(a, (uint32_t)LIFT_EDGE_US);
        lifted = 1;
        for (k = 0; k != n; k += n > 0 ? 1 : -1) edge_push(c0 + (uint64_t)labs(k) * gap, n > 0 ? 1 : -1);
        lift_end = c0 + (uint64_t)labs(n) * gap;
    }
    /* the plant moves once released and once the lift's edges are out: plant edges queued behind
     * the lift came out in a 100 kHz burst after it, and one servo reply in ~5 runs then met the
     * direction pin late (the firmware saturated by encoder interrupts) */
    if ((released || !cfg.hold) && lifted && now_cycles() > lift_end) {
        int torque_on = servo.table[24] != 0;
        double goal = (emu_servo_u16(&servo, 30) - SERVO_CENTER) * SERVO_DEG_PER_COUNT * M_PI / 180.0;
        emu_fmu_set_real(&pid, cfg.servo_vr[0], torque_on ? goal : q_a);
        emu_fmu_set_real(&pid, cfg.servo_vr[1], q_a);
        tau = torque_on ? emu_fmu_get_real(&pid, cfg.servo_vr[2]) : 0.0;
        emu_fmu_set_real(&plant, cfg.plant_vr[4], tau);
        if (emu_fmu_step(&pid, t_plant, h) || emu_fmu_step(&plant, t_plant, h)) {
            logf_("FMU doStep failed at plant time %.6f: stopping", t_plant);
            exit_reason = "FMU doStep failed";
            running = 0;
            return 0;
        }
        t_plant += h;
        q_u = emu_fmu_get_real(&plant, cfg.plant_vr[0]);
        q_a = emu_fmu_get_real(&plant, cfg.plant_vr[1]);
        dq_u = emu_fmu_get_real(&plant, cfg.plant_vr[2]);
        dq_a = emu_fmu_get_real(&plant, cfg.plant_vr[3]);
        if (lifted) enc_move(enc_x, counts_of(q_u), c0, c0 + step);
        enc_x = counts_of(q_u);
    }
    sensors();
    return when + step;
}

static int load_fmus(void)
{
    char err[512];
    int i;
    if (emu_fmu_load(&plant, cfg.plant_dir, cfg.plant_id, cfg.plant_guid, "plant", err, sizeof err) ||
        emu_fmu_load(&pid, cfg.servo_dir, cfg.servo_id, cfg.servo_guid, "servo", err, sizeof err)) {
        fprintf(stderr, "emulator: %s\n", err);
        return -1;
    }
    for (i = 0; i < cfg.n_set; ++i) emu_fmu_set_real(&plant, cfg.set_vr[i], cfg.set_val[i]);
    for (i = 0; i < cfg.n_servo_set; ++i) emu_fmu_set_real(&pid, cfg.servo_set_vr[i], cfg.servo_set_val[i]);
    if (emu_fmu_init(&plant) || emu_fmu_init(&pid)) {
        fprintf(stderr, "emulator: FMU initialization failed\n");
        return -1;
    }
    fmus_loaded = 1;
    q_u = emu_fmu_get_real(&plant, cfg.plant_vr[0]);
    q_a = emu_fmu_get_real(&plant, cfg.plant_vr[1]);
    enc_x = counts_of(q_u);
    sensors();
    return 0;
}

/* ------------------------------------------------------------------ pacing, faults, the poll tick */


/* Behind by more than this, the emulator slips (drops the backlog) instead of catching up at full
 * speed: a catch-up burst runs emulated time faster than the host's clock, so host replies of a
 * normal latency would arrive late in emulated time and trip the firmware's watchdog. */
#define MAX_CATCH_UP_US 2000.0

static void throttle(void)
{
    double wall = mono() - wall0, emu = emu_time(), lag = (wall - emu) * 1e6;
    size_t bin;
    if (cfg.throttle && lag > MAX_CATCH_UP_US) {
        st.slipped_us += lag - MAX_CATCH_UP_US;
        ++st.slips;
        wall0 += (lag - MAX_CATCH_UP_US) * 1e-6;
        logf_("SLIP %.3f ms behind, %.3f ms dropped", lag * 1e-3, (lag - MAX_CATCH_UP_US) * 1e-3);
    }
    if (lag > 0) {
        if (emu > 0.5) { /* after start-up (FMU loading, first page faults) */
            st.lag_sum_us += lag;
            ++st.lag_n;
            if (lag > st.lag_max_us) st.lag_max_us = lag;
            bin = (size_t)(lag / 100.0);
            ++st.lag_hist[bin > 1000 ? 1000 : bin];
        }
    } else {
        ++st.lag_hist[0];
        ++st.lag_n;
        if (cfg.throttle && lag < -50.0) {
            struct timespec ts = {0, (long)(-lag * 1e3)};
            nanosleep(&ts, 0);
        }
    }
}

static double lag_p99(void)
{
    uint64_t total = 0, acc = 0;
    size_t i;
    for (i = 0; i <= 1000; ++i) total += st.lag_hist[i];
    for (i = 0; i <= 1000; ++i) {
        acc += st.lag_hist[i];
        if (acc >= total * 0.99) return i * 100.0;
    }
    return 0;
}

static void reapply_uart_flags(void)
{
    uint32_t flags = 0; /* no stdio line printing, no usleep on status polls */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
}

static avr_cycle_count_t poll_timer(avr_t *a, avr_cycle_count_t when, void *param);

/* A histogram of where the CPU was: pc (a byte address) per flash word. It is the firmware's CPU
 * budget, interrupts included, which no host-side measurement sees (python -m hil.emulator.profile). */
static uint32_t prof_hist[FLASH_WORDS];
static uint64_t prof_samples;

static avr_cycle_count_t profile_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    ++prof_hist[(a->pc >> 1) % FLASH_WORDS];
    ++prof_samples;
    return when + PROFILE_CYCLES;
}

/* One line, before STATS (which stays the last): the non-zero bins as [byte address, samples]. */
static void log_profile(void)
{
    size_t i, n = 0;
    fprintf(stderr, "t=%.6f PROFILE {\"every_cycles\": %u, \"f_cpu\": %u, \"samples\": %llu, \"pc\": [", emu_time(), PROFILE_CYCLES, F_CPU,
            (unsigned long long)prof_samples);
    for (i = 0; i < FLASH_WORDS; ++i)
        if (prof_hist[i]) fprintf(stderr, "%s[%zu, %u]", n++ ? ", " : "", i * 2, prof_hist[i]);
    fprintf(stderr, "]}\n");
}

static void arm_timers(void)
{
    if (cfg.profile) avr_cycle_timer_register(avr, PROFILE_CYCLES, profile_timer, 0);
    avr_cycle_timer_register_usec(avr, POLL_US, poll_timer, 0);
    avr_cycle_timer_register_usec(avr, (uint32_t)lround(cfg.inner_step * 1e6), plant_timer, 0);
    edge_timer_armed = 0;
    if (edge_head != edge_tail) {
        edge_timer_armed = 1;
        avr_cycle_timer_register(avr, 1, edge_timer, 0);
    }
}

static int reboot_due;

static void faults(void)
{
    static int stall_done, silent_done, error_done, reboot_done;
    if (!stall_done && due(cfg.stall_after)) {
        stall_done = stalled = 1;
        logf_("FAULT stall: device -> host bytes are no longer forwarded (the firmware keeps running)");
    }
    if (!silent_done && due(cfg.servo_silent_after)) {
        silent_done = servo.silent = 1;
        logf_("FAULT servo silent: the servo stops answering");
    }
    if (!error_done && due(cfg.servo_error_after)) {
        error_done = 1;
        servo.injected_error = (uint8_t)cfg.servo_error_bits;
        logf_("FAULT servo error bits 0x%02x in every status packet", cfg.servo_error_bits);
    }
    if (!reboot_done && due(cfg.reboot_after)) {
        reboot_done = reboot_due = 1;
    }
    if (due(cfg.disconnect_after)) {
        close_pty();
        logf_("FAULT disconnect: the pty is closed");
        exit_reason = "disconnect fault";
        running = 0;
    }
    if (cfg.duration > 0 && emu_time() >= cfg.duration) {
        exit_reason = "duration reached";
        running = 0;
    }
}

static avr_cycle_count_t poll_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    static double next_report = 1.0;
    (void)param;
    wire_cycles(uart0); /* after the firmware set (or reset) the baud: the transmitters at wire time too */
    wire_cycles(uart1);
    pty_read();
    throttle();
    faults();
    if (emu_time() >= next_report) {
        double lag = (mono() - wall0 - emu_time()) * 1e3;
        logf_("LAG %.3f ms (max %.3f ms)", lag > 0 ? lag : 0.0, st.lag_max_us * 1e-3);
        next_report += 1.0;
    }
    return when + avr_usec_to_cycles(a, POLL_US);
}

static void reboot(void)
{
    uint64_t before = now_cycles();
    logf_("FAULT reboot: reset of the ATmega2560 (the servo keeps its state)");
    avr_reset(avr);
    cycle_base = before - avr->cycle;
    reapply_uart_flags();
    d2h_n = 0;
    h2d_line_busy = 0; /* avr_reset dropped every cycle timer */
    h2d_shift = -1;
    if (d2h_out_n) d2h_frame_left(avr, 0, 0);
    reply_pending = 0;
    uart0_push();
    enc_pins();
    arm_timers();
}

/* ------------------------------------------------------------------ options */
static void usage(void)
{
    fprintf(stderr,
            "usage: acrobot_emulator --firmware ELF --plant DIR --plant-id ID --plant-guid GUID --plant-vr QU,QA,DQU,DQA,TAU\n"
            "       --servo DIR --servo-id ID --servo-guid GUID --servo-vr QREF,QMEAS,TAU,TAUMAX\n"
            "       [--set VR=VALUE]... (plant reals) [--servo-set VR=VALUE]... (servo reals) [--inner-step S] [--encoder-cpr N] [--duration S] [--no-throttle] [--no-hold] [--seed N]\n"
            "       [--link PATH] [--rx-drop F] [--rx-corrupt F] [--tx-drop F] [--tx-corrupt F] [--stall-after S]\n"
            "       [--disconnect-after S] [--reboot-after S] [--servo-silent-after S] [--servo-error-after S] [--servo-error-bits B]\n"
            "       [--lift-at S] [--realtime-priority N (0 = off, default 10)] [--log-frames] [--log-uart] [--profile]\n"
            "       [--inject S:HEX]... (host bytes put on UART0's line at emulated time S, as if the pty gave them)\n"
            "(python -m hil.emulator builds these from the project's FMUs)\n");
}

static int parse_vrs(const char *s, unsigned *out, int n)
{
    int i;
    char *end;
    for (i = 0; i < n; ++i) {
        out[i] = (unsigned)strtoul(s, &end, 10);
        if (end == s || (i < n - 1 && *end != ',')) return -1;
        s = end + 1;
    }
    return 0;
}

/* S:HEX, e.g. 0.05:0a0b00 */
static int parse_inject(const char *s, uint8_t *out, size_t *n, double *at)
{
    char *end;
    *at = strtod(s, &end);
    if (end == s || *end != ':' || *at < 0) return -1;
    for (s = end + 1, *n = 0; s[0] && s[1] && *n < 256; s += 2) {
        unsigned v;
        if (sscanf(s, "%2x", &v) != 1) return -1;
        out[(*n)++] = (uint8_t)v;
    }
    return *s || *n == 0 ? -1 : 0;
}

static int parse_args(int argc, char **argv)
{
    enum { FIRMWARE = 1000, PLANT, PLANT_ID, PLANT_GUID, PLANT_VR, SERVO, SERVO_IDO, SERVO_GUID, SERVO_VR, SET, SERVO_SET,
           INNER, CPR, DURATION, NOTHROTTLE, NOHOLD, SEED, LINK, RXDROP, RXCORRUPT, TXDROP, TXCORRUPT, STALL, DISCONNECT, REBOOT,
           SILENT, ERRAFTER, ERRBITS, LIFT, RTPRIO, LOGFRAMES, LOGUART, INJECT, PROFILE };
    static const struct option opts[] = {
        {"firmware", 1, 0, FIRMWARE}, {"plant", 1, 0, PLANT}, {"plant-id", 1, 0, PLANT_ID}, {"plant-guid", 1, 0, PLANT_GUID},
        {"plant-vr", 1, 0, PLANT_VR}, {"servo", 1, 0, SERVO}, {"servo-id", 1, 0, SERVO_IDO},
        {"servo-guid", 1, 0, SERVO_GUID}, {"servo-vr", 1, 0, SERVO_VR}, {"set", 1, 0, SET}, {"servo-set", 1, 0, SERVO_SET},
        {"inner-step", 1, 0, INNER}, {"encoder-cpr", 1, 0, CPR}, {"duration", 1, 0, DURATION}, {"no-throttle", 0, 0, NOTHROTTLE},
        {"no-hold", 0, 0, NOHOLD}, {"seed", 1, 0, SEED}, {"link", 1, 0, LINK}, {"rx-drop", 1, 0, RXDROP},
        {"rx-corrupt", 1, 0, RXCORRUPT}, {"tx-drop", 1, 0, TXDROP}, {"tx-corrupt", 1, 0, TXCORRUPT}, {"stall-after", 1, 0, STALL},
        {"disconnect-after", 1, 0, DISCONNECT}, {"reboot-after", 1, 0, REBOOT}, {"servo-silent-after", 1, 0, SILENT},
        {"servo-error-after", 1, 0, ERRAFTER}, {"servo-error-bits", 1, 0, ERRBITS}, {"lift-at", 1, 0, LIFT}, {"realtime-priority", 1, 0, RTPRIO}, {"log-frames", 0, 0, LOGFRAMES}, {"log-uart", 0, 0, LOGUART}, {"inject", 1, 0, INJECT}, {"profile", 0, 0, PROFILE}, {0, 0, 0, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "", opts, 0)) != -1) {
        switch (c) {
        case FIRMWARE: cfg.firmware = optarg; break;
        case PLANT: cfg.plant_dir = optarg; break;
        case PLANT_ID: cfg.plant_id = optarg; break;
        case PLANT_GUID: cfg.plant_guid = optarg; break;
        case PLANT_VR: if (parse_vrs(optarg, cfg.plant_vr, 5)) return -1; break;
        case SERVO: cfg.servo_dir = optarg; break;
        case SERVO_IDO: cfg.servo_id = optarg; break;
        case SERVO_GUID: cfg.servo_guid = optarg; break;
        case SERVO_VR: if (parse_vrs(optarg, cfg.servo_vr, 4)) return -1; break;
        case SET:
            if (cfg.n_set >= 32 || sscanf(optarg, "%u=%lf", &cfg.set_vr[cfg.n_set], &cfg.set_val[cfg.n_set]) != 2) return -1;
            ++cfg.n_set;
            break;
        case SERVO_SET:
            if (cfg.n_servo_set >= 8 || sscanf(optarg, "%u=%lf", &cfg.servo_set_vr[cfg.n_servo_set], &cfg.servo_set_val[cfg.n_servo_set]) != 2) return -1;
            ++cfg.n_servo_set;
            break;
        case INNER: cfg.inner_step = atof(optarg); break;
        case CPR: cfg.encoder_cpr = atoi(optarg); break;
        case DURATION: cfg.duration = atof(optarg); break;
        case NOTHROTTLE: cfg.throttle = 0; break;
        case NOHOLD: cfg.hold = 0; break;
        case SEED: cfg.seed = (unsigned)atoi(optarg); break;
        case LINK: cfg.link = optarg; break;
        case RXDROP: cfg.rx_drop = atof(optarg); break;
        case RXCORRUPT: cfg.rx_corrupt = atof(optarg); break;
        case TXDROP: cfg.tx_drop = atof(optarg); break;
        case TXCORRUPT: cfg.tx_corrupt = atof(optarg); break;
        case STALL: cfg.stall_after = atof(optarg); break;
        case DISCONNECT: cfg.disconnect_after = atof(optarg); break;
        case REBOOT: cfg.reboot_after = atof(optarg); break;
        case SILENT: cfg.servo_silent_after = atof(optarg); break;
        case ERRAFTER: cfg.servo_error_after = atof(optarg); break;
        case ERRBITS: cfg.servo_error_bits = (int)strtol(optarg, 0, 0); break;
        case LIFT: cfg.lift_at = atof(optarg); break;
        case RTPRIO: cfg.realtime_priority = atoi(optarg); break;
        case LOGFRAMES: cfg.log_frames = 1; break;
        case LOGUART: cfg.log_uart = 1; break;
        case INJECT:
            if (cfg.n_inject >= 8 || parse_inject(optarg, cfg.inject[cfg.n_inject].bytes, &cfg.inject[cfg.n_inject].n, &cfg.inject[cfg.n_inject].at)) return -1;
            ++cfg.n_inject;
            break;
        case PROFILE: cfg.profile = 1; break;
        default: return -1;
        }
    }
    if (!cfg.firmware || !cfg.plant_dir || !cfg.plant_id || !cfg.plant_guid || !cfg.servo_dir || !cfg.servo_id || !cfg.servo_guid) return -1;
    if (cfg.inner_step <= 0 || cfg.inner_step > 0.002 || cfg.encoder_cpr <= 0) return -1;
    return 0;
}

/* SRAM powers up holding what its cells settle to, not zeros as simavr leaves it: random bytes from
 * /dev/urandom (not from --seed: the firmware's boot_id hashes uninitialised SRAM, and it must differ
 * between fresh processes, as between boots of a board). The startup code initialises .data and
 * .bss over it; .noinit and the stack keep it. */
static void power_up_sram(void)
{
    uint32_t start = 0x200; /* RAMSTART of the ATmega2560: registers and I/O below */
    FILE *f = fopen("/dev/urandom", "rb");
    if (!f || fread(avr->data + start, 1, (size_t)avr->ramend + 1u - start, f) != (size_t)avr->ramend + 1u - start)
        fprintf(stderr, "emulator: cannot read /dev/urandom (%s): SRAM starts zeroed, boot_id repeats between runs\n", strerror(errno));
    if (f) fclose(f);
}

static void on_signal(int sig)
{
    (void)sig;
    running = 0;
}

static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a; (void)how_long; /* pacing is throttle()'s job alone */
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    double t_end;
    int state = cpu_Running, saved_stdout, i;
    memset(&fw, 0, sizeof fw);
    if (parse_args(argc, argv)) {
        usage();
        return 2;
    }
    srand(cfg.seed);
    /* simavr prints "Loaded ..." on stdout: stdout's first line must be the pty path */
    saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    if (elf_read_firmware(cfg.firmware, &fw)) {
        fprintf(stderr, "emulator: cannot read the firmware ELF %s (build it with: python -m hil.firmware.build)\n", cfg.firmware);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        fprintf(stderr, "emulator: this libsimavr has no atmega2560\n");
        return 2;
    }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    power_up_sram();
    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    avr->frequency = F_CPU;
    avr->sleep = no_sleep;
    avr->log = LOG_WARNING;
    reapply_uart_flags();
    uart0 = find_uart('0');
    uart1 = find_uart('1');
    if (!uart0 || !uart1) {
        fprintf(stderr, "emulator: this libsimavr's atmega2560 has no UART0 among its I/O modules\n");
        return 2;
    }
    emu_servo_init(&servo, SERVO_ID, 204, 820);
    if (load_fmus()) return 2;

    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart0_out_cb, 0);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_OUTPUT), uart1_out_cb, 0);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), 0), dir_cb, 0);
    enc_pins();
    arm_timers();
    hook_udr0_read();
    if (cfg.log_uart) avr_irq_register_notify(uart0->rxc.irq + AVR_INT_IRQ_RUNNING, uart0_rx_isr_cb, 0);
    for (i = 0; i < cfg.n_inject; ++i)
        avr_cycle_timer_register(avr, avr_usec_to_cycles(avr, (uint32_t)lround(cfg.inject[i].at * 1e6)), inject_timer, (void *)(intptr_t)i);

    if (open_pty()) {
        fprintf(stderr, "emulator: cannot open a pseudo-terminal: %s\n", strerror(errno));
        return 2;
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    signal(SIGPIPE, SIG_IGN);
    if (cfg.realtime_priority > 0) {
        /* as the virtual bench: a device has a CPU of its own; on a shared machine the emulator
         * otherwise falls behind real time whenever other processes run (Linux's RT throttling
         * keeps 5% for everyone else) */
        struct sched_param sp;
        sp.sched_priority = cfg.realtime_priority;
        if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) fprintf(stderr, "t=0.000000 realtime priority SCHED_FIFO %d\n", cfg.realtime_priority);
        else fprintf(stderr, "t=0.000000 realtime priority not available (%s): lag will follow the machine's load\n", strerror(errno));
    }
    printf("%s\n", pty_path);
    fflush(stdout);
    fprintf(stderr, "t=0.000000 BOOT %s on an emulated atmega2560 at %u MHz, pty %s, inner step %g s, %s\n", cfg.firmware, F_CPU / 1000000u,
            pty_path, cfg.inner_step, cfg.throttle ? "paced to real time" : "unthrottled");
    wall0 = mono();
    while (running) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            exit_reason = state == cpu_Crashed ? "firmware crashed" : "firmware stopped";
            logf_("CPU %s", exit_reason);
            break;
        }
        if (reboot_due) {
            reboot_due = 0;
            reboot();
        }
    }
    t_end = mono() - wall0;
    st.wall_s = t_end;
    st.emu_s = emu_time();
    if (cfg.profile) log_profile();
    fprintf(stderr,
            "t=%.6f STATS {\"exit\": \"%s\", \"emulated_s\": %.6f, \"wall_s\": %.6f, \"speed\": %.4f, \"lag_max_ms\": %.3f, \"lag_p99_ms\": %.3f, "
            "\"lag_mean_ms\": %.4f, \"slips\": %llu, \"slipped_ms\": %.3f, \"host_to_device\": {\"frames\": %llu, \"bytes\": %llu, \"dropped\": %llu, \"corrupted\": %llu, \"overflow\": %llu, \"overrun\": %llu}, "
            "\"device_to_host\": {\"frames\": %llu, \"bytes\": %llu, \"dropped\": %llu, \"corrupted\": %llu, \"overflow\": %llu}, "
            "\"servo\": {\"packets\": %u, \"replies\": %llu, \"checksum_errors\": %u, \"silenced\": %llu, \"bus_contention\": %llu, \"tx_into_receive\": %llu}, "
            "\"encoder\": {\"edges\": %llu, \"late\": %llu}}\n",
            st.emu_s, exit_reason, st.emu_s, st.wall_s, st.emu_s / (st.wall_s > 0 ? st.wall_s : 1), st.lag_max_us * 1e-3, lag_p99() * 1e-3,
            st.lag_n ? st.lag_sum_us / st.lag_n * 1e-3 : 0.0, (unsigned long long)st.slips, st.slipped_us * 1e-3,
            (unsigned long long)st.h2d_frames, (unsigned long long)st.h2d_bytes, (unsigned long long)st.h2d_dropped, (unsigned long long)st.h2d_corrupted, (unsigned long long)st.h2d_overflow, (unsigned long long)st.h2d_overrun,
            (unsigned long long)st.d2h_frames, (unsigned long long)st.d2h_bytes, (unsigned long long)st.d2h_dropped, (unsigned long long)st.d2h_corrupted,
            (unsigned long long)st.d2h_overflow, servo.packets, (unsigned long long)st.servo_replies, servo.checksum_errors,
            (unsigned long long)st.servo_silenced, (unsigned long long)st.bus_contention, (unsigned long long)st.tx_into_receive,
            (unsigned long long)st.edges, (unsigned long long)st.edges_late);
    emu_fmu_free(&pid);
    emu_fmu_free(&plant);
    close_pty();
    avr_terminate(avr);
    return state == cpu_Crashed ? 1 : 0;
}
