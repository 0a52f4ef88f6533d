#include "mpu9250.h"

#include "twi.h"

#define REG_CONFIG 0x1Au
#define REG_GYRO_CONFIG 0x1Bu
#define REG_ACCEL_CONFIG 0x1Cu
#define REG_ACCEL_CONFIG2 0x1Du
#define REG_INT_PIN_CFG 0x37u
#define REG_ACCEL_XOUT_H 0x3Bu
#define REG_PWR_MGMT_1 0x6Bu
#define REG_WHO_AM_I 0x75u
#define AK_ST1 0x02u
#define AK_HXL 0x03u
#define AK_CNTL1 0x0Au
#define AK_ASAX 0x10u

#define G0_M_S2 9.80665
#define ACCEL_LSB_PER_G 4096.0   /* ±8 g */
#define GYRO_LSB_PER_DPS 65.5    /* ±500 °/s */
#define MAG_GAUSS_PER_LSB 0.0015 /* 0.15 µT, 16-bit output */
#define DEG_TO_RAD 0.017453292519943295

static int16_t be16(const uint8_t *b)
{
    return (int16_t)(uint16_t)(((uint16_t)b[0] << 8) | b[1]);
}

static int16_t le16(const uint8_t *b)
{
    return (int16_t)(uint16_t)(((uint16_t)b[1] << 8) | b[0]);
}

bool mpu9250_init(mpu9250_t *m)
{
    uint8_t who = 0u, asa[3];
    uint8_t k;
    m->ok = false;
    if (!twi_write_reg(MPU9250_ADDR, REG_PWR_MGMT_1, 0x01u) || /* wake, PLL clock */
        !twi_read_reg(MPU9250_ADDR, REG_WHO_AM_I, &who, 1u) || (who != 0x71u && who != 0x73u)) {
        return false;
    }
    if (!twi_write_reg(MPU9250_ADDR, REG_CONFIG, 0x03u) ||       /* gyro DLPF 41 Hz */
        !twi_write_reg(MPU9250_ADDR, REG_GYRO_CONFIG, 0x08u) ||  /* ±500 °/s */
        !twi_write_reg(MPU9250_ADDR, REG_ACCEL_CONFIG, 0x10u) || /* ±8 g */
        !twi_write_reg(MPU9250_ADDR, REG_ACCEL_CONFIG2, 0x03u) ||
        !twi_write_reg(MPU9250_ADDR, REG_INT_PIN_CFG, 0x02u)) { /* bypass: AK8963 on our bus */
        return false;
    }
    if (!twi_write_reg(AK8963_ADDR, AK_CNTL1, 0x00u) || !twi_write_reg(AK8963_ADDR, AK_CNTL1, 0x0Fu) ||
        !twi_read_reg(AK8963_ADDR, AK_ASAX, asa, 3u) || !twi_write_reg(AK8963_ADDR, AK_CNTL1, 0x00u) ||
        !twi_write_reg(AK8963_ADDR, AK_CNTL1, 0x16u)) { /* fuse ROM, then 16 bit, 100 Hz */
        return false;
    }
    for (k = 0u; k < 3u; ++k) {
        m->asa[k] = ((double)asa[k] - 128.0) / 256.0 + 1.0;
    }
    m->ok = true;
    return true;
}

bool mpu9250_read(const mpu9250_t *m, double accel_m_s2[3], double gyro_rad_s[3], double mag_gauss[3])
{
    uint8_t b[14], mb[7], st1 = 0u;
    double a[3], g[3], h[3];
    uint8_t k;
    if (!m->ok || !twi_read_reg(MPU9250_ADDR, REG_ACCEL_XOUT_H, b, 14u)) {
        return false;
    }
    for (k = 0u; k < 3u; ++k) {
        /* the chip reads +1 g on Z when level; specific force in FRD is (0, 0, -g) */
        a[k] = (double)be16(&b[2u * k]) / ACCEL_LSB_PER_G * G0_M_S2;
        g[k] = (double)be16(&b[8u + 2u * k]) / GYRO_LSB_PER_DPS * DEG_TO_RAD;
    }
    /* ST1, the data, then ST2 (its read ends the sample); keep the last field when not ready */
    if (twi_read_reg(AK8963_ADDR, AK_ST1, &st1, 1u) && (st1 & 0x01u) &&
        twi_read_reg(AK8963_ADDR, AK_HXL, mb, 7u) && (mb[6] & 0x08u) == 0u) {
        for (k = 0u; k < 3u; ++k) {
            h[k] = (double)le16(&mb[2u * k]) * m->asa[k] * MAG_GAUSS_PER_LSB;
        }
        /* AK8963 axes in the accelerometer's frame: (hy, hx, -hz); then into FRD as below */
        mag_gauss[0] = h[1];
        mag_gauss[1] = -h[0];
        mag_gauss[2] = h[2];
    }
    /* chip X forward, Y left, Z up → body FRD (x, -y, -z) */
    accel_m_s2[0] = a[0];
    accel_m_s2[1] = -a[1];
    accel_m_s2[2] = -a[2];
    gyro_rad_s[0] = g[0];
    gyro_rad_s[1] = -g[1];
    gyro_rad_s[2] = -g[2];
    return true;
}
