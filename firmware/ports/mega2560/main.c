/*
 * rovfw on an Arduino Mega 2560: the tether link's vehicle end (docs/firmware.md).
 *
 * The loop: sensor conversions, then rovfw_poll (serial in, the watchdog and PWM on every
 * pass, a sample every 50 ms). The AVR's own watchdog resets the board if the loop ever
 * stalls for 250 ms; after any reset the ESC pins carry no pulses until pwm_init sets them
 * neutral, and ESCs hold their motors stopped without a signal.
 */
#include <avr/wdt.h>

#include "board.h"
#include "hal_mega.h"
#include "rovfw.h"

static rovfw_t g_fw;

int main(void)
{
    rovfw_hal_t hal;
    rovfw_config_t cfg;
    MCUSR = 0u;
    wdt_disable();
    hal_mega_init(&hal);
    cfg.system_id = ROVFW_SYSTEM_ID;
    cfg.output_count = ROVFW_OUTPUTS;
    cfg.min_us = ROVFW_MIN_US;
    cfg.neutral_us = ROVFW_NEUTRAL_US;
    cfg.max_us = ROVFW_MAX_US;
    cfg.watchdog_ms = ROVFW_WATCHDOG_MS;
    cfg.heartbeat_timeout_ms = ROVFW_HEARTBEAT_TIMEOUT_MS;
    cfg.sample_period_ms = ROVFW_SAMPLE_PERIOD_MS;
    if (rovfw_init(&g_fw, &cfg) != 0) {
        for (;;) { /* a bad build-time configuration: outputs stay neutral */
        }
    }
    g_fw.next_sample_ms = hal.millis(hal.ctx);
    wdt_enable(WDTO_250MS);
    for (;;) {
        wdt_reset();
        hal_mega_poll();
        rovfw_poll(&g_fw, &hal);
    }
}
