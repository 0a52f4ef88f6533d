/*
 * Arduino Mega 2560 (ATmega2560, 16 MHz): the board of the rovfw embedded port (docs/firmware.md).
 *
 *   tether     USART1 (TX1 pin 18, RX1 pin 19) to a MAX3485 RS-485 transceiver, DE+RE on pin 4
 *              (PG5); 115200 baud (U2X, UBRR 16: 117647 baud, +2.1 %, within RS-485 and FTDI
 *              tolerance; use 250000 or 500000 for an exact divisor)
 *   ESCs       Timer1 OC1A/B/C (pins 11, 12, 13) and Timer3 OC3A/B/C (pins 5, 2, 3): thrusters
 *              1..6 in the vehicle file's order; fast PWM, 0.5 µs resolution, ROVFW_ESC_HZ
 *   I2C        SDA pin 20, SCL pin 21, 400 kHz, 3.3 V level shifter: MS5803-14BA at 0x76,
 *              MPU-9250 at 0x68 (its AK8963 magnetometer at 0x0C through the bypass)
 *   battery    A0 through a 100k/8.2k divider (48 V → 3.64 V against the 5 V reference)
 *   current    A1, a 40 mV/A Hall sensor at 2.5 V zero (ROVFW_HAVE_CURRENT)
 *   leak       pin 22 (PA0), high = water (Blue Robotics SOS probes)
 */
#ifndef ROVFW_BOARD_H
#define ROVFW_BOARD_H

#ifndef ROVFW_ESC_HZ
#define ROVFW_ESC_HZ 400u /* 50..400: the frame rate of the ESCs' PWM */
#endif
#if ROVFW_ESC_HZ < 50 || ROVFW_ESC_HZ > 400
#error "ROVFW_ESC_HZ must be within 50..400 Hz"
#endif

#define ROVFW_TETHER_BAUD_UBRR 16u /* U2X: 16 MHz / (8 × (16 + 1)) ≈ 117647 baud */
#define ROVFW_OUTPUTS 6u
#define ROVFW_SYSTEM_ID 1u
#define ROVFW_MIN_US 1100u
#define ROVFW_NEUTRAL_US 1500u
#define ROVFW_MAX_US 1900u
#define ROVFW_WATCHDOG_MS 500u
#define ROVFW_SAMPLE_PERIOD_MS 50u /* 20 Hz */

#define ROVFW_BATTERY_V_PER_COUNT (5.0 / 1023.0 * (100.0 + 8.2) / 8.2)
#define ROVFW_HAVE_CURRENT 1
#define ROVFW_CURRENT_A_PER_COUNT (5.0 / 1023.0 / 0.040)
#define ROVFW_CURRENT_ZERO_COUNTS 512.0

#endif
