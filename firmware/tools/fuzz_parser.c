/*
 * Fuzz harness of the firmware's MAVLink framer and decoder (tests/test_firmware_c.py).
 *
 * Reads a byte stream (a file, or stdin) and feeds it, in chunks of pseudo-random sizes
 * (seeded), both to the bare framer and to a whole rovfw_t, whose watchdog and sample encoder
 * run between chunks. Prints the counters, which the test compares with the contract's Python
 * framer (firmware_bridge.link.MavlinkFramer) on the same bytes. Built with
 * -fsanitize=address,undefined: any report aborts with a non-zero status.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_config.h"
#include "rovfw.h"

static unsigned long g_frames;
static unsigned long g_ids_sum;

static void on_frame(void *arg, const rovfw_frame_t *fr)
{
    (void)arg;
    g_frames++;
    g_ids_sum += fr->msgid + fr->len;
}

static uint32_t xorshift(uint32_t *s)
{
    uint32_t x = *s;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

int main(int argc, char **argv)
{
    static rovfw_framer_t framer;
    static rovfw_health_t health;
    static rovfw_t fw;
    static uint8_t chunk[4096];
    static uint8_t out[ROVFW_SAMPLE_BUF];
    rovfw_config_t cfg;
    rovfw_reading_t r;
    rovfw_power_t p;
    uint32_t seed = 12345u, now = 0u;
    FILE *in = stdin;
    size_t got;
    unsigned long reads = 0u;
    if (argc > 1 && strcmp(argv[1], "-") != 0) {
        in = fopen(argv[1], "rb");
        if (in == NULL) {
            perror(argv[1]);
            return 2;
        }
    }
    if (argc > 2) {
        seed = (uint32_t)strtoul(argv[2], NULL, 10) | 1u;
    }
    host_config(&cfg);
    if (rovfw_init(&fw, &cfg) != 0) {
        return 2;
    }
    rovfw_framer_init(&framer);
    memset(&health, 0, sizeof health);
    memset(&r, 0, sizeof r);
    memset(&p, 0, sizeof p);
    r.pressure_pa = 101325.0;
    r.accel_m_s2[2] = -9.80665;
    for (;;) {
        size_t want = 1u + xorshift(&seed) % sizeof chunk;
        uint8_t k;
        got = fread(chunk, 1u, want, in);
        if (got == 0u) {
            break;
        }
        reads++;
        rovfw_framer_feed(&framer, &health, chunk, got, on_frame, NULL);
        rovfw_receive(&fw, chunk, got, now);
        now += 1u + xorshift(&seed) % 100u;
        rovfw_update_outputs(&fw, now, (reads & 1u) != 0u);
        for (k = 0u; k < cfg.output_count; ++k) {
            if (fw.outputs_us[k] < cfg.min_us || fw.outputs_us[k] > cfg.max_us) {
                fprintf(stderr, "output %u out of range: %u\n", (unsigned)k, (unsigned)fw.outputs_us[k]);
                return 3;
            }
        }
        r.time_boot_ms = now;
        r.has_position = (reads & 3u) == 0u;
        if (rovfw_sample(&fw, &r, &p, out, sizeof out) == 0u) {
            return 4;
        }
    }
    if (in != stdin) {
        fclose(in);
    }
    if (health.crc_errors != fw.health.crc_errors || health.dropped_bytes != fw.health.dropped_bytes) {
        fprintf(stderr, "framer and core disagree\n");
        return 5;
    }
    printf("reads=%lu frames=%lu crc_errors=%lu dropped_bytes=%lu ids_sum=%lu commands=%lu heartbeats_ok=%d\n",
           reads, g_frames, (unsigned long)health.crc_errors, (unsigned long)health.dropped_bytes, g_ids_sum,
           (unsigned long)fw.health.commands, fw.have_hb ? 1 : 0);
    return 0;
}
