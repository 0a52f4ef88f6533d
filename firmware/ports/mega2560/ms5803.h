/* MS5803-14BA pressure sensor (TE Connectivity), I2C: a non-blocking conversion cycle,
 * D1 (pressure) then D2 (temperature) at OSR 4096 (9.04 ms each), first and second order
 * compensation as in the datasheet. */
#ifndef ROVFW_MS5803_H
#define ROVFW_MS5803_H
#include <stdbool.h>
#include <stdint.h>

typedef struct {
    uint16_t c[7]; /* PROM C1..C6 (c[1..6]), c[0] the factory word */
    uint8_t state;
    uint32_t t_ms;
    uint32_t d1;
    bool valid;
    double pressure_pa, temperature_c;
} ms5803_t;

bool ms5803_init(ms5803_t *s, uint8_t addr);
/* Advance the conversion cycle (call every loop pass); false on a bus error. */
bool ms5803_poll(ms5803_t *s, uint8_t addr, uint32_t now_ms);
/* Pure: raw D1, D2 and the PROM → Pa and °C (host-testable). */
void ms5803_compensate(const uint16_t c[7], uint32_t d1, uint32_t d2, double *pressure_pa,
                       double *temperature_c);
#endif
