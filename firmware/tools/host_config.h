/* The configuration the host-side test tools (fuzz_parser.c, poll_host.c) run the core with:
 * Leonard's six outputs on 1100/1500/1900 us, a 500 ms watchdog, 20 Hz samples. */
#ifndef ROVFW_TOOLS_HOST_CONFIG_H
#define ROVFW_TOOLS_HOST_CONFIG_H

#include <string.h>

#include "rovfw.h"

static void host_config(rovfw_config_t *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->system_id = 1u;
    cfg->output_count = 6u;
    cfg->min_us = 1100u;
    cfg->neutral_us = 1500u;
    cfg->max_us = 1900u;
    cfg->watchdog_ms = 500u;
    cfg->heartbeat_timeout_ms = ROVFW_HEARTBEAT_TIMEOUT_MS;
    cfg->sample_period_ms = 50u;
}

#endif
