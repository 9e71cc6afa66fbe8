/* DS3231 driver: see ds3231.h. Registers 0x00..0x06 hold seconds, minutes, hours (24 h),
 * weekday, date, month (bit 7: century) and year in BCD; 0x0F bit 7 is OSF. */
#include "ds3231.h"

#include <avr/io.h>
#include <util/twi.h>

#define TWI_WAIT 2000u /* polls of TWINT per bus event: ~0.5 ms at 16 MHz (an event is 22 us) */

void ds3231_init(void)
{
    TWSR = 0;                                   /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / 400000UL - 16) / 2); /* 400 kHz */
    TWCR = _BV(TWEN);
}

/* Start a bus event and wait until TWINT is set with the expected status (or `alt`). Polled
 * until the status matches, not just TWINT: simavr 1.6 still shows TWINT (with the previous
 * status) for the 9 us of a simulated byte after it was cleared; real parts clear it at once,
 * where a wrong status just ends in the bounded wait (an error). */
static int twi_go2(uint8_t cr, uint8_t expect, uint8_t alt)
{
    TWCR = cr | _BV(TWINT) | _BV(TWEN);
    for (uint16_t i = 0; i < TWI_WAIT; i++)
        if ((TWCR & _BV(TWINT)) && (TW_STATUS == expect || TW_STATUS == alt))
            return 0;
    return -1;
}

static int twi_go(uint8_t cr, uint8_t expect) { return twi_go2(cr, expect, expect); }

static void twi_stop(void) { TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO); }

static int twi_start(uint8_t addr_rw, uint8_t start_status)
{
    if (twi_go(_BV(TWSTA), start_status))
        return -1;
    TWDR = addr_rw;
    if (addr_rw & 1)
        return twi_go(0, TW_MR_SLA_ACK);
    /* SLA+W acknowledged: 0x18 (simavr 1.6 reports 0x28, data ACK, here) */
    return twi_go2(0, TW_MT_SLA_ACK, TW_MT_DATA_ACK);
}

static int regs_read(uint8_t reg, uint8_t *buf, uint8_t n)
{
    int r = -1;
    if (twi_start(DS3231_ADDR << 1, TW_START))
        goto out;
    TWDR = reg;
    if (twi_go(0, TW_MT_DATA_ACK))
        goto out;
    if (twi_start((DS3231_ADDR << 1) | 1, TW_REP_START))
        goto out;
    for (uint8_t i = 0; i < n; i++) {
        uint8_t last = i + 1 == n;
        if (twi_go(last ? 0 : _BV(TWEA), last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK))
            goto out;
        buf[i] = TWDR;
    }
    r = 0;
out:
    twi_stop();
    return r;
}

static int regs_write(uint8_t reg, const uint8_t *buf, uint8_t n)
{
    int r = -1;
    if (twi_start(DS3231_ADDR << 1, TW_START))
        goto out;
    TWDR = reg;
    if (twi_go(0, TW_MT_DATA_ACK))
        goto out;
    for (uint8_t i = 0; i < n; i++) {
        TWDR = buf[i];
        if (twi_go(0, TW_MT_DATA_ACK))
            goto out;
    }
    r = 0;
out:
    twi_stop();
    return r;
}

static uint8_t bcd(uint8_t v) { return (uint8_t)((v >> 4) * 10 + (v & 15)); }
static uint8_t tobcd(uint8_t v) { return (uint8_t)(((v / 10) << 4) | (v % 10)); }

/* Days since 1970-01-01 of a date of 2000..2199 (H. Hinnant's days_from_civil). */
static uint32_t days_from_civil(uint16_t y, uint8_t m, uint8_t d)
{
    y = (uint16_t)(y - (m <= 2));
    uint16_t era = y / 400, yoe = (uint16_t)(y - era * 400);
    uint16_t doy = (uint16_t)((153u * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1);
    uint32_t doe = (uint32_t)yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return (uint32_t)era * 146097UL + doe - 719468UL;
}

int ds3231_read(uint32_t *secs, uint8_t *osf)
{
    uint8_t r[7], st;
    if (regs_read(0x00, r, 7) || regs_read(0x0F, &st, 1))
        return -1;
    uint16_t year = (uint16_t)(2000 + bcd(r[6]) + ((r[5] & 0x80) ? 100 : 0));
    uint32_t days = days_from_civil(year, bcd(r[5] & 0x1F), bcd(r[4] & 0x3F));
    *secs = days * 86400UL + bcd(r[2] & 0x3F) * 3600UL + bcd(r[1] & 0x7F) * 60UL + bcd(r[0] & 0x7F);
    *osf = (st & 0x80) != 0;
    return 0;
}

int ds3231_write(uint32_t secs)
{
    uint32_t days = secs / 86400UL, rem = secs % 86400UL;
    /* civil_from_days (H. Hinnant) */
    uint32_t z = days + 719468UL, era = z / 146097UL, doe = z - era * 146097UL;
    uint32_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    uint32_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100), mp = (5 * doy + 2) / 153;
    uint8_t d = (uint8_t)(doy - (153 * mp + 2) / 5 + 1);
    uint8_t m = (uint8_t)(mp < 10 ? mp + 3 : mp - 9);
    uint16_t y = (uint16_t)(yoe + era * 400 + (m <= 2));
    uint8_t r[7] = {
        tobcd((uint8_t)(rem % 60)),
        tobcd((uint8_t)(rem / 60 % 60)),
        tobcd((uint8_t)(rem / 3600)),
        (uint8_t)((days + 4) % 7 + 1), /* 1970-01-01 was a Thursday: 1 = Sunday */
        tobcd(d),
        (uint8_t)(tobcd(m) | (y >= 2100 ? 0x80 : 0)),
        tobcd((uint8_t)(y % 100)),
    };
    uint8_t st = 0x08; /* OSF cleared, EN32kHz kept on (the robot's clock counts it) */
    if (regs_write(0x00, r, 7) || regs_write(0x0F, &st, 1))
        return -1;
    return 0;
}
