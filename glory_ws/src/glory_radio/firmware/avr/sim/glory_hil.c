/* Hardware in the loop, simulated: the Glory firmware (glory_avr.elf) on simavr's ATmega328P
 * at 16 MHz, with its radio UART fed byte by byte at given times, a DS3231 on the I2C bus, the
 * DS3231's 32.768 kHz output on T0, and the EEPROM kept across reboots.
 *
 *   glory_hil FIRMWARE.elf SCRIPT TRACE
 *
 * SCRIPT, one command per line (times in microseconds since the simulation's cycle 0, sorted):
 *   world US            the world's time at cycle 0 [us since 1970] (the DS3231 keeps it)
 *   rtc_lost            the DS3231 starts with its oscillator-stop flag set (it lost time)
 *   rtc_offset US       the DS3231 runs this far ahead of the world (negative: behind)
 *   eeprom HEX          the EEPROM's first bytes at power-up (the rest 0xFF)
 *   b US BYTE           a byte (decimal) whose reception completes at US (RXC raised)
 *   reset US            a reset (power cycle: RAM lost) at US; the EEPROM and the DS3231 stay
 *   reset_after_ee N    a reset right after the N-th EEPROM byte write (1-based, all boots)
 *   end US              stop at US
 * TRACE, one event per line, times in cycles:
 *   P CYCLE PIN VALUE   a traced pin changed (B0..B3 STEP, C0..C3 DIR, B5 LED, D7 EN, D3 READY)
 *   R CYCLE BYTE OK     a byte's reception completed (OK 0: the UART was off, byte lost)
 *   F START END         a frame decoded (grx2_feed of its delimiter: the PD5 profiling pin)
 *   M START END         a MAC computed (the PB4 profiling pin)
 *   W CYCLE N           the N-th EEPROM byte write started
 *   Z CYCLE             a reset
 *   T CYCLE             the firmware started its step clock (Timer1; ticks every 16 000 cycles)
 *   E HEX               the EEPROM (1024 bytes) a boot finds
 *   I SECOND BUSY       CPU cycles not asleep in that simulated second
 *   X NAME VALUE...     the summary at the end (uart latency, stack, counters, eeprom, baud)
 * Exit status 0; 2 on a bad script or firmware, with a one-line reason.
 *
 *   glory_hil --live FIRMWARE.elf EEPROM_FILE
 *
 * Live: the firmware in real time (paced to this computer's clock, which is also the DS3231's
 * world), its UART fed with the bytes read from stdin (at most one per byte time), the EEPROM
 * loaded from EEPROM_FILE (1024 bytes) and saved back every simulated second and at the end of
 * stdin. stdout, one line per event: `S WORLD_US D1 D2 D3 D4` for every step the motors make
 * (the rising STEP edges, each moving motor's direction from its DIR pin), `C N0 .. N34` the
 * receiver's counters every second. The emulator node's `backend: avr` (glory_radio.avr_backend).
 *
 * Debugging (environment): GLORY_HIL_LOG=N simavr's log level, GLORY_HIL_TWI=1 the I2C
 * messages, GLORY_HIL_PROFILE=S a histogram of the PCs after second S, GLORY_HIL_IRQTRACE=A,B
 * the interrupt vectors entered between A and B us.
 */
#define _GNU_SOURCE
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <sys/time.h>
#include <unistd.h>

#include "avr_eeprom.h"
#include "avr_ioport.h"
#include "avr_timer.h"
#include "avr_twi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"
#include "sim_io.h"

#define F_CPU 16000000ull
#define CYC_PER_US 16ull
#define UDR0_ADDR 0xC6
#define UCSR0B_ADDR 0xC1
#define UBRR0L_ADDR 0xC4
#define UBRR0H_ADDR 0xC5
#define UCSR0A_ADDR 0xC0
#define RXEN0_BIT 4
#define MAX_CMDS 4000000

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "glory_hil: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(2);
}

typedef struct {
    uint64_t t_us;
    int kind; /* 'b' byte, 'r' reset, 'e' end */
    int value;
} cmd_t;

static avr_t *avr;
static FILE *trace;
static cmd_t *cmds;
static size_t n_cmds, next_cmd;
static int64_t world0_us, rtc_offset_us;
static int rtc_osf;
static uint8_t eeprom_init[1024];
static size_t eeprom_init_len;
static long reset_after_ee = -1;
static int want_reset, done;
static int live;                   /* --live: real time, bytes from stdin, steps to stdout */
static uint8_t dir_level[4];       /* the DIR pins */
static uint64_t group_cycle;       /* the rising STEP edges of the step being reported */
static int8_t group_dir[4];
static int group_open;
static avr_uart_t *uart;
static avr_irq_t *uart_in;

/* ------------------------------------------------------------------ measurements */

static uint64_t rx_pending_cycle, lat_max, lat_sum, lat_n, rx_bytes, rx_lost, rx_backlog;
static uint64_t frame_start, mac_start;
static uint64_t ee_writes;
static uint64_t busy_second[1 << 16];
static unsigned max_second;
static uint16_t stack_lo_addr, ram_end;
static unsigned stack_max;
static uint32_t counters_ptr_addr;

static uint8_t udr_read(struct avr_t *a, avr_io_addr_t addr, void *param);
static avr_io_read_t uart_read_orig;
static void *uart_read_param;

static uint8_t udr_read(struct avr_t *a, avr_io_addr_t addr, void *param)
{
    (void)param;
    if (rx_pending_cycle) {
        uint64_t lat = a->cycle - rx_pending_cycle;
        lat_sum += lat;
        lat_n++;
        if (lat > lat_max)
            lat_max = lat;
        rx_pending_cycle = 0;
    }
    return uart_read_orig(a, addr, uart_read_param);
}

static avr_io_write_t eecr_write_orig;
static void *eecr_write_param;
static void eecr_write(struct avr_t *a, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    /* EEPE (bit 1) set while EEMPE (bit 2) is: a byte write starts */
    if ((v & 0x02) && (a->data[addr] & 0x04)) {
        ee_writes++;
        fprintf(trace, "W %" PRIu64 " %" PRIu64 "\n", a->cycle, ee_writes);
        if (reset_after_ee > 0 && (long)ee_writes == reset_after_ee)
            want_reset = 1;
    }
    eecr_write_orig(a, addr, v, eecr_write_param);
}

/* TCCR1B written: the firmware's step clock (Timer1) starts; its 1 ms ticks follow from here. */
static avr_io_write_t tccr1b_write_orig;
static void *tccr1b_write_param;
static void tccr1b_write(struct avr_t *a, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    if (v & 7 && !(a->data[addr] & 7))
        fprintf(trace, "T %" PRIu64 "\n", a->cycle);
    tccr1b_write_orig(a, addr, v, tccr1b_write_param);
}

/* The stack's high-water mark: painted (0xC5) from _end up at every boot. */
static void measure_stack(void)
{
    if (!stack_lo_addr)
        return;
    unsigned a = stack_lo_addr;
    while (a <= ram_end && avr->data[a] == 0xC5)
        a++;
    unsigned depth = ram_end + 1 - a;
    if (depth > stack_max)
        stack_max = depth;
}

/* ------------------------------------------------------------------ pins */

static void pin_changed(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    const char *name = (const char *)param;
    uint64_t c = avr->cycle;
    if (!strcmp(name, "D5")) {
        if (value)
            frame_start = c;
        else if (frame_start)
            fprintf(trace, "F %" PRIu64 " %" PRIu64 "\n", frame_start, c);
        return;
    }
    if (!strcmp(name, "B4")) {
        if (value)
            mac_start = c;
        else if (mac_start)
            fprintf(trace, "M %" PRIu64 " %" PRIu64 "\n", mac_start, c);
        return;
    }
    fprintf(trace, "P %" PRIu64 " %s %u\n", c, name, value & 1);
    if (name[0] == 'C' && name[1] < '4')
        dir_level[name[1] - '0'] = value & 1;
    if (live && name[0] == 'B' && name[1] < '4' && (value & 1)) {
        if (!group_open || group_cycle != c) {
            memset(group_dir, 0, sizeof group_dir);
            group_open = 1;
            group_cycle = c;
        }
        group_dir[name[1] - '0'] = dir_level[name[1] - '0'] ? 1 : -1;
    }
}

static uint64_t irq_lo, irq_hi;
static void vec_running(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    if (value && avr->cycle >= irq_lo && avr->cycle < irq_hi)
        fprintf(stderr, "vec %d %" PRIu64 "\n", (int)(intptr_t)param, (uint64_t)(avr->cycle / CYC_PER_US));
}

static const char *PINS[] = {"B0", "B1", "B2", "B3", "B4", "B5", "C0", "C1",
                             "C2", "C3", "D3", "D5", "D7"};

static void attach_pins(void)
{
    for (size_t i = 0; i < sizeof PINS / sizeof *PINS; i++) {
        avr_irq_t *irq =
            avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(PINS[i][0]), PINS[i][1] - '0');
        avr_irq_register_notify(irq, pin_changed, (void *)PINS[i]);
    }
}

/* ------------------------------------------------------------------ DS3231 */

static avr_irq_t *ds_irq;
static uint8_t ds_reg[0x13];
static uint8_t ds_selected, ds_ptr, ds_index, ds_wrote_time;
static int64_t ds_base_secs, ds_base_world_us; /* time registers = base + (world - base_world) */

static int64_t world_us(void) { return world0_us + (int64_t)(avr->cycle / CYC_PER_US); }

static uint8_t tobcd(unsigned v) { return (uint8_t)(((v / 10) << 4) | (v % 10)); }
static unsigned bcd(uint8_t v) { return (v >> 4) * 10u + (v & 15u); }

static int64_t days_from_civil(int64_t y, unsigned m, unsigned d)
{
    y -= m <= 2;
    int64_t era = (y >= 0 ? y : y - 399) / 400;
    unsigned yoe = (unsigned)(y - era * 400);
    unsigned doy = (153 * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1;
    unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + (int64_t)doe - 719468;
}

static void ds_latch(void)
{
    int64_t s = ds_base_secs + (world_us() - ds_base_world_us) / 1000000;
    int64_t days = s / 86400, rem = s % 86400;
    int64_t z = days + 719468, era = (z >= 0 ? z : z - 146096) / 146097;
    unsigned doe = (unsigned)(z - era * 146097);
    unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100), mp = (5 * doy + 2) / 153;
    unsigned d = doy - (153 * mp + 2) / 5 + 1, m = mp < 10 ? mp + 3 : mp - 9;
    int64_t y = (int64_t)yoe + era * 400 + (m <= 2);
    ds_reg[0] = tobcd((unsigned)(rem % 60));
    ds_reg[1] = tobcd((unsigned)(rem / 60 % 60));
    ds_reg[2] = tobcd((unsigned)(rem / 3600));
    ds_reg[3] = (uint8_t)((days + 4) % 7 + 1);
    ds_reg[4] = tobcd(d);
    ds_reg[5] = (uint8_t)(tobcd(m) | (y >= 2100 ? 0x80 : 0));
    ds_reg[6] = tobcd((unsigned)(y % 100));
    ds_reg[0x0F] = (uint8_t)((ds_reg[0x0F] & 0x7F) | (rtc_osf ? 0x80 : 0));
}

static void ds_set_time_from_regs(void)
{
    int64_t y = 2000 + bcd(ds_reg[6]) + ((ds_reg[5] & 0x80) ? 100 : 0);
    int64_t days = days_from_civil(y, bcd(ds_reg[5] & 0x1F), bcd(ds_reg[4] & 0x3F));
    ds_base_secs = days * 86400 + bcd(ds_reg[2] & 0x3F) * 3600 + bcd(ds_reg[1] & 0x7F) * 60 +
                   bcd(ds_reg[0] & 0x7F);
    ds_base_world_us = world_us(); /* writing the seconds restarts the DS3231's second */
}

static void ds_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_twi_msg_irq_t v;
    v.u.v = value;
    if (getenv("GLORY_HIL_TWI"))
        fprintf(stderr, "twi %" PRIu64 " msg %02x addr %02x data %02x\n", avr->cycle, v.u.twi.msg,
                v.u.twi.addr, v.u.twi.data);
    if (v.u.twi.msg & TWI_COND_STOP) {
        if (ds_selected && ds_wrote_time)
            ds_set_time_from_regs();
        ds_selected = 0;
        ds_wrote_time = 0;
    }
    if (v.u.twi.msg & TWI_COND_START) {
        ds_selected = 0;
        ds_index = 0;
        if ((v.u.twi.addr >> 1) == 0x68) {
            ds_selected = v.u.twi.addr;
            ds_latch(); /* the DS3231 copies its time to the read buffer at a START */
            avr_raise_irq(ds_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, ds_selected, 1));
        }
    }
    if (!ds_selected)
        return;
    if (v.u.twi.msg & TWI_COND_WRITE) {
        avr_raise_irq(ds_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, ds_selected, 1));
        if (ds_index++ == 0) {
            ds_ptr = v.u.twi.data;
        } else {
            if (ds_ptr <= 6)
                ds_wrote_time = 1;
            if (ds_ptr == 0x0F && !(v.u.twi.data & 0x80))
                rtc_osf = 0;
            if (ds_ptr < sizeof ds_reg)
                ds_reg[ds_ptr] = v.u.twi.data;
            ds_ptr = (uint8_t)((ds_ptr + 1) % sizeof ds_reg);
        }
    }
    if (v.u.twi.msg & TWI_COND_READ) {
        uint8_t data = ds_reg[ds_ptr];
        ds_ptr = (uint8_t)((ds_ptr + 1) % sizeof ds_reg);
        avr_raise_irq(ds_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, ds_selected, data));
    }
}

static const char *DS_IRQ_NAMES[2] = {"8>ds3231.out", "32<ds3231.in"};

static void ds_attach(void)
{
    ds_irq = avr_alloc_irq(&avr->irq_pool, 0, 2, DS_IRQ_NAMES);
    avr_irq_register_notify(ds_irq + TWI_IRQ_OUTPUT, ds_hook, NULL);
    avr_connect_irq(ds_irq + TWI_IRQ_INPUT,
                    avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT));
    avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                    ds_irq + TWI_IRQ_OUTPUT);
    ds_reg[0x0E] = 0x1C;
    ds_reg[0x0F] = 0x08; /* EN32kHz */
    ds_base_secs = (world0_us + rtc_offset_us) / 1000000;
    ds_base_world_us = world0_us - (world0_us + rtc_offset_us) % 1000000;
}

/* The 32.768 kHz output on T0: simavr's virtual external clock of Timer0. */
static void clock_32k(void)
{
    uint8_t on = 1;
    float f = 32768.0f;
    if (avr_ioctl(avr, AVR_IOCTL_TIMER_SET_VIRTCLK('0'), &on) < 0 ||
        avr_ioctl(avr, AVR_IOCTL_TIMER_SET_FREQCLK('0'), &f) < 0)
        die("this simavr has no virtual external clock for Timer0 (simavr >= 1.6 needed)");
}

/* ------------------------------------------------------------------ the UART, the script */

static avr_cycle_count_t on_event(struct avr_t *a, avr_cycle_count_t when, void *param);

static void schedule_next(void)
{
    if (next_cmd >= n_cmds)
        return;
    uint64_t at = cmds[next_cmd].t_us * CYC_PER_US;
    if (cmds[next_cmd].kind == 'b')
        at -= 16; /* the byte enters the UART 16 cycles before its RXC */
    avr_cycle_count_t now = avr->cycle;
    avr_cycle_timer_register(avr, at > now ? at - now : 1, on_event, NULL);
}

static avr_cycle_count_t on_event(struct avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)when;
    (void)param;
    while (next_cmd < n_cmds) {
        cmd_t *c = &cmds[next_cmd];
        uint64_t at = c->t_us * CYC_PER_US - (c->kind == 'b' ? 16 : 0);
        if (at > a->cycle)
            break;
        next_cmd++;
        if (c->kind == 'b') {
            int on = (a->data[UCSR0B_ADDR] >> RXEN0_BIT) & 1;
            if (on && uart->input.read != uart->input.write)
                rx_backlog++;
            uart->cycles_per_byte = 16; /* the byte completes 16 cycles from now */
            if (on) {
                avr_raise_irq(uart_in, (uint32_t)c->value);
                rx_pending_cycle = a->cycle + 16;
                rx_bytes++;
            } else {
                rx_lost++;
            }
            fprintf(trace, "R %" PRIu64 " %d %d\n", a->cycle + 16, c->value, on);
        } else if (c->kind == 'r') {
            want_reset = 1;
            break;
        } else {
            done = 1;
            break;
        }
    }
    schedule_next();
    return 0;
}

static void load_script(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f)
        die("cannot open script '%s'", path);
    cmds = calloc(MAX_CMDS, sizeof *cmds);
    char *line = NULL;
    size_t cap = 0;
    long lineno = 0;
    uint64_t last = 0;
    while (getline(&line, &cap, f) > 0) {
        lineno++;
        char word[32];
        long long a = 0, b = 0;
        if (sscanf(line, "%31s", word) != 1)
            continue;
        cmd_t c = {0, 0, 0};
        if (!strcmp(word, "world") && sscanf(line, "%*s %lld", &a) == 1) {
            world0_us = a;
            continue;
        } else if (!strcmp(word, "rtc_lost")) {
            rtc_osf = 1;
            continue;
        } else if (!strcmp(word, "rtc_offset") && sscanf(line, "%*s %lld", &a) == 1) {
            rtc_offset_us = a;
            continue;
        } else if (!strcmp(word, "reset_after_ee") && sscanf(line, "%*s %lld", &a) == 1) {
            reset_after_ee = (long)a;
            continue;
        } else if (!strcmp(word, "eeprom")) {
            char hex[2100];
            if (sscanf(line, "%*s %2099s", hex) != 1 || strlen(hex) % 2 || strlen(hex) > 2048)
                die("%s:%ld: eeprom needs up to 1024 bytes of hex", path, lineno);
            eeprom_init_len = strlen(hex) / 2;
            for (size_t i = 0; i < eeprom_init_len; i++) {
                unsigned v;
                sscanf(hex + 2 * i, "%2x", &v);
                eeprom_init[i] = (uint8_t)v;
            }
            continue;
        } else if (!strcmp(word, "b") && sscanf(line, "%*s %lld %lld", &a, &b) == 2) {
            c = (cmd_t){(uint64_t)a, 'b', (int)b};
        } else if (!strcmp(word, "reset") && sscanf(line, "%*s %lld", &a) == 1) {
            c = (cmd_t){(uint64_t)a, 'r', 0};
        } else if (!strcmp(word, "end") && sscanf(line, "%*s %lld", &a) == 1) {
            c = (cmd_t){(uint64_t)a, 'e', 0};
        } else {
            die("%s:%ld: unknown command '%s' (world, rtc_lost, rtc_offset, eeprom, b, reset, "
                "reset_after_ee, end)",
                path, lineno, word);
        }
        if (c.t_us < last || c.t_us < 1)
            die("%s:%ld: times must be sorted and positive", path, lineno);
        if (n_cmds == MAX_CMDS)
            die("%s: more than %d timed commands", path, MAX_CMDS);
        last = c.t_us;
        cmds[n_cmds++] = c;
    }
    free(line);
    fclose(f);
    if (!n_cmds || cmds[n_cmds - 1].kind != 'e')
        die("%s: the script must end with 'end US'", path);
}

/* ------------------------------------------------------------------ main */

static void no_sleep(struct avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long;
}

static void dump_eeprom(const char *tag)
{
    uint8_t ee[1024];
    avr_eeprom_desc_t g = {ee, 0, sizeof ee};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &g);
    fprintf(trace, "%s ", tag);
    for (size_t i = 0; i < sizeof ee; i++)
        fprintf(trace, "%02x", ee[i]);
    fprintf(trace, "\n");
}

static void boot(void)
{
    dump_eeprom("E"); /* what this boot finds */
    /* a power cycle: the RAM is lost (random-looking, not the last run's) */
    for (unsigned a = 0x100; a <= ram_end; a++)
        avr->data[a] = (uint8_t)(a * 37u + 11u);
    avr_reset(avr);
    avr->sleep = no_sleep;
    clock_32k();
    schedule_next();
}

static void save_eeprom(const char *path)
{
    uint8_t ee[1024];
    avr_eeprom_desc_t g = {ee, 0, sizeof ee};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &g);
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    FILE *f = fopen(tmp, "wb");
    if (!f || fwrite(ee, 1, sizeof ee, f) != sizeof ee || fclose(f) || rename(tmp, path))
        fprintf(stderr, "glory_hil: cannot save the EEPROM to '%s'\n", path);
}

static void print_counters(void)
{
    if (!counters_ptr_addr)
        return;
    unsigned p = avr->data[counters_ptr_addr & 0xFFFF] |
                 avr->data[(counters_ptr_addr & 0xFFFF) + 1] << 8;
    printf("C");
    for (unsigned i = 0; i < 35; i++) {
        uint32_t v = 0;
        for (int k = 3; k >= 0; k--)
            v = v << 8 | avr->data[p + 4 * i + k];
        printf(" %" PRIu32, v);
    }
    printf("\n");
}

/* Live: report the finished step, keep the simulation at the wall clock, take stdin's bytes.
 * 1 when the simulation must wait (it is ahead of the wall clock). */
static int live_step(int64_t wall0, uint64_t *last_byte_us, uint64_t *next_report,
                     const char *ee_file)
{
    if (group_open && avr->cycle > group_cycle) {
        group_open = 0;
        printf("S %" PRId64 " %d %d %d %d\n", world0_us + (int64_t)(group_cycle / CYC_PER_US),
               group_dir[0], group_dir[1], group_dir[2], group_dir[3]);
    }
    if (avr->cycle >= *next_report) {
        *next_report += F_CPU;
        print_counters();
        save_eeprom(ee_file);
    }
    struct timeval tv;
    gettimeofday(&tv, NULL);
    int64_t wall = (int64_t)tv.tv_sec * 1000000 + tv.tv_usec - wall0;
    uint64_t sim_us = avr->cycle / CYC_PER_US;
    int ahead = (int64_t)sim_us >= wall;
    fd_set fds;
    FD_ZERO(&fds);
    FD_SET(0, &fds);
    struct timeval wait = {0, ahead ? 1000 : 0};
    if (!ahead && (sim_us & 1023)) /* behind: look at stdin every ~1 ms of simulated time */
        return 0;
    if (select(1, &fds, NULL, NULL, &wait) > 0) {
        uint8_t buf[256];
        ssize_t n = read(0, buf, sizeof buf);
        if (n <= 0) {
            save_eeprom(ee_file);
            done = 1;
            return 1;
        }
        int idle = next_cmd >= n_cmds;
        for (ssize_t i = 0; i < n && n_cmds < MAX_CMDS; i++) {
            uint64_t t = sim_us + 100 > *last_byte_us + 1613 ? sim_us + 100 : *last_byte_us + 1613;
            cmds[n_cmds++] = (cmd_t){t, 'b', buf[i]};
            *last_byte_us = t;
        }
        if (idle)
            schedule_next();
    }
    return ahead;
}

int main(int argc, char **argv)
{
    if (argc == 4 && !strcmp(argv[1], "--live")) {
        live = 1;
        argv++; /* FIRMWARE.elf EEPROM_FILE */
    } else if (argc != 4) {
        die("usage: glory_hil FIRMWARE.elf SCRIPT TRACE, or glory_hil --live FIRMWARE.elf "
            "EEPROM_FILE");
    }
    static union {
        elf_firmware_t f;
        char pad[1 << 16];
    } fw;
    if (elf_read_firmware(argv[1], &fw.f))
        die("cannot read firmware '%s' (build it: make firmware)", argv[1]);
    const char *ee_file = NULL;
    if (live) {
        ee_file = argv[2];
        FILE *f = fopen(ee_file, "rb");
        if (!f || fread(eeprom_init, 1, sizeof eeprom_init, f) != sizeof eeprom_init)
            die("cannot read 1024 bytes of EEPROM from '%s'", ee_file);
        fclose(f);
        eeprom_init_len = sizeof eeprom_init;
        struct timeval tv;
        gettimeofday(&tv, NULL);
        world0_us = (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
        cmds = calloc(MAX_CMDS, sizeof *cmds);
        trace = fopen("/dev/null", "w");
        setvbuf(stdout, NULL, _IOLBF, 0);
    } else {
        load_script(argv[2]);
        trace = fopen(argv[3], "w");
    }
    if (!trace)
        die("cannot write trace '%s'", argv[3]);
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr)
        die("simavr has no atmega328p");
    avr_init(avr);
    avr->log = getenv("GLORY_HIL_LOG") ? atoi(getenv("GLORY_HIL_LOG")) : 0;
    avr_load_firmware(avr, &fw.f);
    avr->frequency = (uint32_t)F_CPU;
    ram_end = avr->ramend;
    for (uint32_t i = 0; i < fw.f.symbolcount; i++) {
        if (!strcmp(fw.f.symbol[i]->symbol, "_end"))
            stack_lo_addr = (uint16_t)(fw.f.symbol[i]->addr & 0xFFFF);
        if (!strcmp(fw.f.symbol[i]->symbol, "rx_counters"))
            counters_ptr_addr = fw.f.symbol[i]->addr;
    }
    if (!stack_lo_addr)
        die("firmware '%s' has no _end symbol (not a Glory ELF?)", argv[1]);
    uint8_t ee[1024];
    memset(ee, 0xFF, sizeof ee);
    memcpy(ee, eeprom_init, eeprom_init_len);
    avr_eeprom_desc_t d = {ee, 0, sizeof ee};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (!strcmp(io->kind, "uart"))
            uart = (avr_uart_t *)io;
    if (!uart)
        die("no UART in this simavr core");
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    uart_read_orig = avr->io[AVR_DATA_TO_IO(UDR0_ADDR)].r.c;
    uart_read_param = avr->io[AVR_DATA_TO_IO(UDR0_ADDR)].r.param;
    avr->io[AVR_DATA_TO_IO(UDR0_ADDR)].r.c = udr_read;
    avr_io_addr_t eecr = 0x3F; /* EECR's data address */
    eecr_write_orig = avr->io[AVR_DATA_TO_IO(eecr)].w.c;
    eecr_write_param = avr->io[AVR_DATA_TO_IO(eecr)].w.param;
    if (!eecr_write_orig)
        die("simavr's EEPROM has no EECR handler");
    avr->io[AVR_DATA_TO_IO(eecr)].w.c = eecr_write;
    tccr1b_write_orig = avr->io[AVR_DATA_TO_IO(0x81)].w.c;
    tccr1b_write_param = avr->io[AVR_DATA_TO_IO(0x81)].w.param;
    if (!tccr1b_write_orig)
        die("simavr's Timer1 has no TCCR1B handler");
    avr->io[AVR_DATA_TO_IO(0x81)].w.c = tccr1b_write;
    attach_pins();
    ds_attach();
    if (getenv("GLORY_HIL_IRQTRACE")) {
        unsigned long long lo, hi;
        sscanf(getenv("GLORY_HIL_IRQTRACE"), "%llu,%llu", &lo, &hi);
        irq_lo = lo * CYC_PER_US;
        irq_hi = hi * CYC_PER_US;
        for (int v = 1; v < 26; v++)
            avr_irq_register_notify(avr_get_interrupt_irq(avr, (uint8_t)v) + AVR_INT_IRQ_RUNNING,
                                    vec_running, (void *)(intptr_t)v);
    }
    boot();
    int baud_checked = 0;
    uint16_t sp_min = 0xFFFF;
    uint32_t sp_min_pc = 0;
    static uint32_t pc_hist[0x4000];
    int prof = getenv("GLORY_HIL_PROFILE") ? atoi(getenv("GLORY_HIL_PROFILE")) : 0;
    int64_t wall0 = world0_us;
    uint64_t last_byte_us = 0, next_report = F_CPU;
    while (!done) {
        if (live && live_step(wall0, &last_byte_us, &next_report, ee_file))
            continue;
        uint64_t c0 = avr->cycle;
        int sleeping = avr->state == cpu_Sleeping;
        int st = avr_run(avr);
        if (!sleeping && prof && c0 > (uint64_t)prof * F_CPU) {
            pc_hist[(avr->pc >> 1) & 0x3FFF]++;
        }
        /* Busy: the cycles of the calls that started and ended running. A call that executed
         * SLEEP also jumped to the next timer event (counted idle, bar the instruction). */
        uint64_t spent = sleeping ? 0 : avr->state == cpu_Sleeping ? 1 : avr->cycle - c0;
        unsigned s = (unsigned)(c0 / F_CPU);
        if (s < (1u << 16)) {
            busy_second[s] += spent;
            if (s > max_second)
                max_second = s;
        }
        uint16_t sp = (uint16_t)(avr->data[0x5D] | avr->data[0x5E] << 8);
        if (sp < sp_min) {
            sp_min = sp;
            sp_min_pc = avr->pc;
        }
        if (st == cpu_Done || st == cpu_Crashed)
            die("the firmware stopped (state %d) at cycle %" PRIu64 ", pc 0x%x", st, avr->cycle,
                avr->pc);
        if (!baud_checked && ((avr->data[UCSR0B_ADDR] >> RXEN0_BIT) & 1)) {
            baud_checked = 1;
            unsigned ubrr = avr->data[UBRR0L_ADDR] | (avr->data[UBRR0H_ADDR] & 0x0F) << 8;
            unsigned div = (avr->data[UCSR0A_ADDR] & 0x02) ? 8 : 16;
            fprintf(trace, "X baud %.1f\n", (double)F_CPU / (div * (ubrr + 1.0)));
        }
        if (want_reset) {
            want_reset = 0;
            measure_stack();
            fprintf(trace, "Z %" PRIu64 "\n", avr->cycle);
            baud_checked = 0;
            boot();
        }
    }
    measure_stack();
    if (prof)
        for (unsigned i = 0; i < 0x4000; i++)
            if (pc_hist[i])
                fprintf(stderr, "pc %04x %u\n", i * 2, pc_hist[i]);
    for (unsigned s = 0; s <= max_second; s++)
        fprintf(trace, "I %u %" PRIu64 "\n", s, busy_second[s]);
    fprintf(trace, "X uart_latency_cycles %" PRIu64 " %" PRIu64 " %" PRIu64 "\n", lat_max,
            lat_n ? lat_sum / lat_n : 0, lat_n);
    fprintf(trace, "X bytes %" PRIu64 " lost %" PRIu64 " backlog %" PRIu64 "\n", rx_bytes,
            rx_lost, rx_backlog);
    fprintf(trace, "X stack_bytes %u\n", stack_max);
    fprintf(trace, "X stack_deepest sp 0x%04x pc 0x%05x\n", sp_min, sp_min_pc);
    fprintf(trace, "X static_end 0x%04x ramend 0x%04x\n", stack_lo_addr, ram_end);
    if (counters_ptr_addr) {
        unsigned p = avr->data[counters_ptr_addr & 0xFFFF] |
                     avr->data[(counters_ptr_addr & 0xFFFF) + 1] << 8;
        fprintf(trace, "X counters");
        for (unsigned i = 0; i < 35; i++) {
            uint32_t v = 0;
            for (int k = 3; k >= 0; k--)
                v = v << 8 | avr->data[p + 4 * i + k];
            fprintf(trace, " %" PRIu32, v);
        }
        fprintf(trace, "\n");
    }
    dump_eeprom("X eeprom");
    fprintf(trace, "X ram ");
    for (unsigned a = 0; a <= ram_end; a++)
        fprintf(trace, "%02x", avr->data[a]);
    fprintf(trace, "\n");
    fprintf(trace, "X cycles %" PRIu64 "\n", avr->cycle);
    fclose(trace);
    return 0;
}
