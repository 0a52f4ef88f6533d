/* MPU-9250 (InvenSense) IMU over I2C, with its AK8963 magnetometer in bypass mode.
 * ±8 g, ±500 °/s, 41 Hz DLPF; magnetometer 16 bit, 100 Hz continuous, factory sensitivity
 * adjustment applied. Output in the body frame FRD for the chip mounted X forward, Z up
 * (change mpu9250_to_body for another mounting). */
#ifndef ROVFW_MPU9250_H
#define ROVFW_MPU9250_H
#include <stdbool.h>
#include <stdint.h>

#define MPU9250_ADDR 0x68u
#define AK8963_ADDR 0x0Cu

typedef struct {
    double asa[3]; /* AK8963 sensitivity adjustment */
    bool ok;
} mpu9250_t;

bool mpu9250_init(mpu9250_t *m);
/* specific force m/s², rate rad/s, field gauss, all FRD; false on a bus error */
bool mpu9250_read(const mpu9250_t *m, double accel_m_s2[3], double gyro_rad_s[3], double mag_gauss[3]);
#endif
