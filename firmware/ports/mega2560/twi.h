/* Blocking I2C master on the ATmega2560 TWI, with a bounded wait: a sensor that stops
 * answering fails the call, never hangs the loop (and so never the watchdog). */
#ifndef ROVFW_TWI_H
#define ROVFW_TWI_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

void twi_init(uint32_t scl_hz);
bool twi_write(uint8_t addr, const uint8_t *data, size_t len);
bool twi_read(uint8_t addr, uint8_t *data, size_t len);
/* write reg, repeated start, read len bytes */
bool twi_read_reg(uint8_t addr, uint8_t reg, uint8_t *data, size_t len);
bool twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value);
#endif
