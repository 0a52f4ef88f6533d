#include "ms5803.h"

#include "twi.h"

#define CMD_RESET 0x1Eu
#define CMD_D1_4096 0x48u
#define CMD_D2_4096 0x58u
#define CMD_ADC_READ 0x00u
#define CMD_PROM 0xA0u
#define CONVERSION_MS 10u

enum { IDLE, WAIT_D1, WAIT_D2 };

static bool command(uint8_t addr, uint8_t cmd)
{
    return twi_write(addr, &cmd, 1u);
}

static bool read_adc(uint8_t addr, uint32_t *out)
{
    uint8_t b[3];
    if (!twi_read_reg(addr, CMD_ADC_READ, b, 3u)) {
        return false;
    }
    *out = ((uint32_t)b[0] << 16) | ((uint32_t)b[1] << 8) | b[2];
    return *out != 0u; /* 0: read before the conversion ended */
}

bool ms5803_init(ms5803_t *s, uint8_t addr)
{
    uint8_t k;
    s->state = IDLE;
    s->valid = false;
    if (!command(addr, CMD_RESET)) {
        return false;
    }
    {
        volatile uint32_t spin; /* 2.8 ms reload after reset */
        for (spin = 0u; spin < 20000u; ++spin) {
        }
    }
    for (k = 0u; k < 7u; ++k) {
        uint8_t b[2];
        if (!twi_read_reg(addr, (uint8_t)(CMD_PROM + 2u * k), b, 2u)) {
            return false;
        }
        s->c[k] = (uint16_t)(((uint16_t)b[0] << 8) | b[1]);
    }
    return true;
}

void ms5803_compensate(const uint16_t c[7], uint32_t d1, uint32_t d2, double *pressure_pa,
                       double *temperature_c)
{
    int64_t dT = (int64_t)d2 - ((int64_t)c[5] << 8);
    int64_t temp = 2000 + ((dT * (int64_t)c[6]) >> 23);
    int64_t off = ((int64_t)c[2] << 16) + (((int64_t)c[4] * dT) >> 7);
    int64_t sens = ((int64_t)c[1] << 15) + (((int64_t)c[3] * dT) >> 8);
    int64_t t2, off2, sens2, p;
    if (temp < 2000) { /* second order, low temperature */
        int64_t d = temp - 2000;
        t2 = (3 * dT * dT) >> 33;
        off2 = (3 * d * d) / 2;
        sens2 = (5 * d * d) / 8;
        if (temp < -1500) {
            int64_t e = temp + 1500;
            off2 += 7 * e * e;
            sens2 += 4 * e * e;
        }
    } else {
        int64_t d = temp - 2000;
        t2 = (7 * dT * dT) >> 37;
        off2 = (d * d) / 16;
        sens2 = 0;
    }
    temp -= t2;
    off -= off2;
    sens -= sens2;
    p = ((((int64_t)d1 * sens) >> 21) - off) >> 15; /* 0.1 mbar = 10 Pa */
    *pressure_pa = (double)p * 10.0;
    *temperature_c = (double)temp / 100.0;
}

bool ms5803_poll(ms5803_t *s, uint8_t addr, uint32_t now_ms)
{
    uint32_t d2;
    switch (s->state) {
    case IDLE:
        if (!command(addr, CMD_D1_4096)) {
            return false;
        }
        s->state = WAIT_D1;
        s->t_ms = now_ms;
        return true;
    case WAIT_D1:
        if ((uint32_t)(now_ms - s->t_ms) < CONVERSION_MS) {
            return true;
        }
        if (!read_adc(addr, &s->d1) || !command(addr, CMD_D2_4096)) {
            s->state = IDLE;
            return false;
        }
        s->state = WAIT_D2;
        s->t_ms = now_ms;
        return true;
    default:
        if ((uint32_t)(now_ms - s->t_ms) < CONVERSION_MS) {
            return true;
        }
        s->state = IDLE;
        if (!read_adc(addr, &d2)) {
            return false;
        }
        ms5803_compensate(s->c, s->d1, d2, &s->pressure_pa, &s->temperature_c);
        s->valid = true;
        return true;
    }
}
