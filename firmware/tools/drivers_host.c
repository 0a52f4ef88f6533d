/*
 * The Mega 2560 port's sensor drivers (ports/mega2560/ms5803.c, mpu9250.c) on the host,
 * against simulated I2C devices: the byte parsing, the axis mapping into FRD and the
 * MS5803 compensation are checked by tests/test_firmware_c.py without a board.
 *
 *   drivers_host C1 C2 C3 C4 C5 C6 D1 D2   → one line of readings
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mpu9250.h"
#include "ms5803.h"
#include "twi.h"

#define MS5803_ADDR 0x76u

static uint16_t g_prom[7];
static uint32_t g_d1, g_d2, g_adc;
static uint8_t g_mpu[128];
static uint8_t g_ak[32];

void twi_init(uint32_t scl_hz)
{
    (void)scl_hz;
}

bool twi_write(uint8_t addr, const uint8_t *data, size_t len)
{
    if (addr == MS5803_ADDR && len == 1u) {
        if (data[0] == 0x48u) {
            g_adc = g_d1;
        } else if (data[0] == 0x58u) {
            g_adc = g_d2;
        }
        return true;
    }
    if (addr == MPU9250_ADDR && len == 2u) {
        g_mpu[data[0] & 0x7Fu] = data[1];
        return true;
    }
    if (addr == AK8963_ADDR && len == 2u) {
        g_ak[data[0] & 0x1Fu] = data[1];
        return true;
    }
    return false;
}

bool twi_read(uint8_t addr, uint8_t *data, size_t len)
{
    (void)addr;
    (void)data;
    (void)len;
    return false;
}

bool twi_read_reg(uint8_t addr, uint8_t reg, uint8_t *data, size_t len)
{
    size_t k;
    if (addr == MS5803_ADDR) {
        if (reg == 0x00u && len == 3u) {
            data[0] = (uint8_t)(g_adc >> 16);
            data[1] = (uint8_t)(g_adc >> 8);
            data[2] = (uint8_t)g_adc;
            g_adc = 0u; /* read once per conversion */
            return true;
        }
        if (reg >= 0xA0u && reg <= 0xACu && len == 2u) {
            uint16_t w = g_prom[(reg - 0xA0u) / 2u];
            data[0] = (uint8_t)(w >> 8);
            data[1] = (uint8_t)w;
            return true;
        }
        return false;
    }
    for (k = 0u; k < len; ++k) {
        if (addr == MPU9250_ADDR) {
            data[k] = g_mpu[(reg + k) & 0x7Fu];
        } else if (addr == AK8963_ADDR) {
            data[k] = g_ak[(reg + k) & 0x1Fu];
        } else {
            return false;
        }
    }
    return true;
}

bool twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value)
{
    uint8_t b[2];
    b[0] = reg;
    b[1] = value;
    return twi_write(addr, b, 2u);
}

static void be(uint8_t *p, int v)
{
    p[0] = (uint8_t)((unsigned)v >> 8);
    p[1] = (uint8_t)v;
}

int main(int argc, char **argv)
{
    mpu9250_t imu;
    ms5803_t baro;
    double a[3], g[3], m[3] = {0.0, 0.0, 0.0};
    uint32_t now = 0u;
    int k;
    if (argc != 9) {
        fprintf(stderr, "usage: drivers_host C1 C2 C3 C4 C5 C6 D1 D2\n");
        return 2;
    }
    for (k = 0; k < 6; ++k) {
        g_prom[k + 1] = (uint16_t)strtoul(argv[k + 1], NULL, 10);
    }
    g_d1 = (uint32_t)strtoul(argv[7], NULL, 10);
    g_d2 = (uint32_t)strtoul(argv[8], NULL, 10);
    /* the chip level and at rest, X forward, Z up: +1 g on its Z; 1 °/s about its X */
    g_mpu[0x75] = 0x71u;
    be(&g_mpu[0x3B], 0);
    be(&g_mpu[0x3D], 0);
    be(&g_mpu[0x3F], 4096);
    be(&g_mpu[0x43], 66); /* 65.5 LSB per °/s: 66 → 1.0076 °/s */
    be(&g_mpu[0x45], 0);
    be(&g_mpu[0x47], 0);
    /* AK8963: ASA 128 (×1.0), data ready, HX 100, HY 200, HZ 300 (little endian), ST2 0 */
    g_ak[0x10] = g_ak[0x11] = g_ak[0x12] = 128u;
    g_ak[0x02] = 0x01u;
    g_ak[0x03] = 100u;
    g_ak[0x05] = 200u;
    g_ak[0x07] = 44u; /* 300 = 0x012C */
    g_ak[0x08] = 1u;
    if (!mpu9250_init(&imu) || !mpu9250_read(&imu, a, g, m)) {
        fprintf(stderr, "mpu9250 failed\n");
        return 1;
    }
    if (!ms5803_init(&baro, MS5803_ADDR)) {
        fprintf(stderr, "ms5803 init failed\n");
        return 1;
    }
    while (!baro.valid && now < 1000u) {
        if (!ms5803_poll(&baro, MS5803_ADDR, now)) {
            fprintf(stderr, "ms5803 poll failed at %u ms\n", (unsigned)now);
            return 1;
        }
        now += 1u;
    }
    printf("accel %.6f %.6f %.6f gyro %.6f %.6f %.6f mag %.6f %.6f %.6f pressure %.3f temperature %.3f "
           "after_ms %u\n",
           a[0], a[1], a[2], g[0], g[1], g[2], m[0], m[1], m[2], baro.pressure_pa, baro.temperature_c,
           (unsigned)now);
    return 0;
}
