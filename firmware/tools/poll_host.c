/*
 * rovfw_poll, the embedded ports' real-time pace, on a simulated board: a millisecond clock
 * that the harness advances, a tether fed from a script, PWM and serial output recorded
 * (tests/test_firmware_c.py).
 *
 *   poll_host SCRIPT END_MS     SCRIPT: lines "t_ms hexbytes" (bytes arriving at t_ms)
 *   stdout: "pwm T v1 v2 ..." whenever the outputs change, then "tx HEX" (all bytes sent)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_config.h"
#include "rovfw.h"

#define MAX_RX 65536u
#define MAX_TX 262144u

typedef struct {
    uint32_t now;
    uint8_t rx[MAX_RX];
    size_t rx_len, rx_pos;
    uint32_t rx_at[MAX_RX]; /* arrival time of each byte */
    uint8_t tx[MAX_TX];
    size_t tx_len;
    uint16_t last[ROVFW_MAX_OUTPUTS];
    bool have_last;
} board_t;

static size_t b_read(void *ctx, uint8_t *buf, size_t cap)
{
    board_t *b = (board_t *)ctx;
    size_t n = 0u;
    while (n < cap && b->rx_pos < b->rx_len && b->rx_at[b->rx_pos] <= b->now) {
        buf[n++] = b->rx[b->rx_pos++];
    }
    return n;
}

static void b_write(void *ctx, const uint8_t *buf, size_t len)
{
    board_t *b = (board_t *)ctx;
    if (b->tx_len + len <= MAX_TX) {
        memcpy(&b->tx[b->tx_len], buf, len);
        b->tx_len += len;
    }
}

static uint32_t b_millis(void *ctx)
{
    return ((board_t *)ctx)->now;
}

static void b_pwm(void *ctx, const uint16_t *us, uint8_t count)
{
    board_t *b = (board_t *)ctx;
    uint8_t k;
    if (b->have_last && memcmp(b->last, us, count * sizeof us[0]) == 0) {
        return;
    }
    memcpy(b->last, us, count * sizeof us[0]);
    b->have_last = true;
    printf("pwm %lu", (unsigned long)b->now);
    for (k = 0u; k < count; ++k) {
        printf(" %u", (unsigned)us[k]);
    }
    printf("\n");
}

static bool b_sensors(void *ctx, rovfw_reading_t *r)
{
    board_t *b = (board_t *)ctx;
    r->pressure_pa = 101325.0 + (double)b->now;
    r->temperature_c = 20.0;
    r->accel_m_s2[2] = -9.80665;
    r->mag_gauss[0] = 0.21;
    r->mag_gauss[2] = 0.42;
    return true;
}

static void b_power(void *ctx, rovfw_power_t *p)
{
    (void)ctx;
    p->voltage_v = 48.0;
    p->current_a = 0.3;
    p->leak = false;
}

int main(int argc, char **argv)
{
    static board_t b;
    static rovfw_t fw;
    rovfw_hal_t hal;
    rovfw_config_t cfg;
    FILE *f;
    char line[8192];
    uint32_t end_ms;
    size_t k;
    if (argc != 3 || (f = fopen(argv[1], "r")) == NULL) {
        fprintf(stderr, "usage: poll_host SCRIPT END_MS\n");
        return 2;
    }
    end_ms = (uint32_t)strtoul(argv[2], NULL, 10);
    while (fgets(line, sizeof line, f) != NULL) {
        char *hex = NULL;
        uint32_t t = (uint32_t)strtoul(line, &hex, 10);
        while (*hex == ' ') {
            ++hex;
        }
        while (hex[0] != '\0' && hex[1] != '\0' && hex[0] != '\n' && b.rx_len < MAX_RX) {
            char pair[3];
            pair[0] = hex[0];
            pair[1] = hex[1];
            pair[2] = '\0';
            b.rx_at[b.rx_len] = t;
            b.rx[b.rx_len++] = (uint8_t)strtoul(pair, NULL, 16);
            hex += 2;
        }
    }
    fclose(f);
    host_config(&cfg);
    if (rovfw_init(&fw, &cfg) != 0) {
        return 2;
    }
    memset(&hal, 0, sizeof hal);
    hal.ctx = &b;
    hal.serial_read = b_read;
    hal.serial_write = b_write;
    hal.millis = b_millis;
    hal.pwm_write = b_pwm;
    hal.read_sensors = b_sensors;
    hal.read_power = b_power;
    for (b.now = 0u; b.now <= end_ms; ++b.now) { /* one loop pass per millisecond */
        rovfw_poll(&fw, &hal);
    }
    printf("tx ");
    for (k = 0u; k < b.tx_len; ++k) {
        printf("%02x", b.tx[k]);
    }
    printf("\n");
    return 0;
}
