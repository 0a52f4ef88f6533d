#ifndef ROVFW_HAL_MEGA_H
#define ROVFW_HAL_MEGA_H
#include "rovfw.h"

/* Start the clock, tether UART, ESC PWM (neutral from the first pulse), ADC and sensors. */
void hal_mega_init(rovfw_hal_t *hal);
/* Sensor conversions that take longer than a loop pass (call every pass). */
void hal_mega_poll(void);
/* Bytes the tether UART could not take (TX buffer full), since start. */
uint32_t hal_mega_tx_dropped(void);
#endif
