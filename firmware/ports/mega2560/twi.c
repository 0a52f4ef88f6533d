#include "twi.h"

#include <avr/io.h>
#include <util/twi.h>

#define TWI_SPIN_LIMIT 20000u /* ≈ 5 ms at 16 MHz: far beyond one byte at 400 kHz */

static bool twi_wait(void)
{
    uint16_t spins = 0u;
    while ((TWCR & (1u << TWINT)) == 0u) {
        if (++spins >= TWI_SPIN_LIMIT) {
            return false;
        }
    }
    return true;
}

static bool twi_start(uint8_t sla_rw)
{
    uint8_t st;
    TWCR = (uint8_t)((1u << TWINT) | (1u << TWSTA) | (1u << TWEN));
    if (!twi_wait()) {
        return false;
    }
    st = TW_STATUS;
    if (st != TW_START && st != TW_REP_START) {
        return false;
    }
    TWDR = sla_rw;
    TWCR = (uint8_t)((1u << TWINT) | (1u << TWEN));
    if (!twi_wait()) {
        return false;
    }
    st = TW_STATUS;
    return st == TW_MT_SLA_ACK || st == TW_MR_SLA_ACK;
}

static void twi_stop(void)
{
    TWCR = (uint8_t)((1u << TWINT) | (1u << TWSTO) | (1u << TWEN));
}

void twi_init(uint32_t scl_hz)
{
    TWSR = 0u; /* prescaler 1 */
    TWBR = (uint8_t)(((F_CPU / scl_hz) - 16u) / 2u);
    TWCR = (uint8_t)(1u << TWEN);
}

static bool write_bytes(const uint8_t *data, size_t len)
{
    size_t k;
    for (k = 0u; k < len; ++k) {
        TWDR = data[k];
        TWCR = (uint8_t)((1u << TWINT) | (1u << TWEN));
        if (!twi_wait() || TW_STATUS != TW_MT_DATA_ACK) {
            return false;
        }
    }
    return true;
}

static bool read_bytes(uint8_t *data, size_t len)
{
    size_t k;
    for (k = 0u; k < len; ++k) {
        bool last = k + 1u == len;
        TWCR = (uint8_t)((1u << TWINT) | (1u << TWEN) | (last ? 0u : (1u << TWEA)));
        if (!twi_wait()) {
            return false;
        }
        data[k] = TWDR;
    }
    return true;
}

bool twi_write(uint8_t addr, const uint8_t *data, size_t len)
{
    bool ok = twi_start((uint8_t)(addr << 1)) && write_bytes(data, len);
    twi_stop();
    return ok;
}

bool twi_read(uint8_t addr, uint8_t *data, size_t len)
{
    bool ok = twi_start((uint8_t)((addr << 1) | 1u)) && read_bytes(data, len);
    twi_stop();
    return ok;
}

bool twi_read_reg(uint8_t addr, uint8_t reg, uint8_t *data, size_t len)
{
    bool ok = twi_start((uint8_t)(addr << 1)) && write_bytes(&reg, 1u) &&
              twi_start((uint8_t)((addr << 1) | 1u)) && read_bytes(data, len);
    twi_stop();
    return ok;
}

bool twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value)
{
    uint8_t b[2];
    b[0] = reg;
    b[1] = value;
    return twi_write(addr, b, 2u);
}
