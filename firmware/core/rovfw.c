/*
 * rovfw: the firmware-link contract (docs/firmware-link.md), vehicle side. See rovfw.h.
 *
 * Mirrors sitl/firmware.py (FirmwareEmulator) and firmware_bridge/link.py (MavlinkFramer,
 * FirmwareLink) rule for rule, so that one contract suite (tests/test_contract.py) runs
 * against both. Rounding is half to even, as Python's round().
 */
#include "rovfw.h"

#include <math.h>
#include <string.h>

#include "rovfw_mavlink.h"

#define STX_V2 0xFDu
#define HEADER_LEN 10u
#define SIGNATURE_LEN 13u
#define ARMED MAV_MODE_FLAG_SAFETY_ARMED
#define G0_M_S2 9.80665

/* ------------------------------------------------------------------ message table */

#ifdef ROVFW_TABLE_IN_FLASH
#ifdef __AVR__
#include <avr/pgmspace.h>
#else
#define PROGMEM
#define memcpy_P memcpy
#endif

static const mavlink_msg_entry_t rovfw_msg_entries[] PROGMEM = MAVLINK_MESSAGE_CRCS;

/* The generated lookup, reading the table from flash (it is sorted by msgid). */
const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid)
{
    static mavlink_msg_entry_t e;
    uint16_t lo = 0u, hi = (uint16_t)(sizeof rovfw_msg_entries / sizeof rovfw_msg_entries[0]);
    while (lo < hi) {
        uint16_t mid = (uint16_t)(lo + (hi - lo) / 2u);
        memcpy_P(&e, &rovfw_msg_entries[mid], sizeof e);
        if (e.msgid == msgid) {
            return &e;
        }
        if (e.msgid < msgid) {
            lo = (uint16_t)(mid + 1u);
        } else {
            hi = mid;
        }
    }
    return NULL;
}
#endif

/* ------------------------------------------------------------------ framer */

void rovfw_framer_init(rovfw_framer_t *f)
{
    memset(f, 0, sizeof *f);
}

static uint16_t frame_crc(const uint8_t *frame, uint8_t plen, uint8_t crc_extra)
{
    uint16_t crc;
    size_t k;
    crc_init(&crc);
    for (k = 1u; k < HEADER_LEN + plen; ++k) {
        crc_accumulate(frame[k], &crc);
    }
    crc_accumulate(crc_extra, &crc);
    return crc;
}

/* One pass over the buffer, as MavlinkFramer.feed: a candidate starts at 0xFD with a plausible
 * header (known id, payload within that message's length, no unknown incompat flag); a
 * rejected candidate costs one byte and the scan resumes right after its start byte. */
static void framer_scan(rovfw_framer_t *f, rovfw_health_t *h,
                        void (*on_frame)(void *, const rovfw_frame_t *), void *arg)
{
    const uint8_t *buf = f->buf;
    size_t n = f->len;
    size_t i = 0u;
    while (i < n) {
        const mavlink_msg_entry_t *e;
        uint8_t plen, incompat;
        uint32_t msgid;
        size_t flen;
        uint16_t crc;
        if (buf[i] != STX_V2) {
            h->dropped_bytes++;
            i++;
            continue;
        }
        if (n - i < HEADER_LEN) {
            break; /* wait for the rest of the header */
        }
        plen = buf[i + 1u];
        incompat = buf[i + 2u];
        msgid = (uint32_t)buf[i + 7u] | ((uint32_t)buf[i + 8u] << 8) | ((uint32_t)buf[i + 9u] << 16);
        e = mavlink_get_msg_entry(msgid);
        if (e == NULL || plen > e->max_msg_len || (incompat & (uint8_t)~MAVLINK_IFLAG_SIGNED) != 0u) {
            h->dropped_bytes++;
            i++;
            continue;
        }
        flen = HEADER_LEN + plen + 2u + ((incompat & MAVLINK_IFLAG_SIGNED) ? SIGNATURE_LEN : 0u);
        if (n - i < flen) {
            break; /* wait for the rest of the frame */
        }
        crc = frame_crc(&buf[i], plen, e->crc_extra);
        if (buf[i + HEADER_LEN + plen] != (uint8_t)(crc & 0xFFu) ||
            buf[i + HEADER_LEN + plen + 1u] != (uint8_t)(crc >> 8)) {
            if (!f->resyncing) {
                h->crc_errors++;
                f->resyncing = true;
            }
            h->dropped_bytes++;
            i++;
            continue;
        }
        f->resyncing = false;
        if (on_frame != NULL) {
            rovfw_frame_t fr;
            memset(&fr, 0, sizeof fr);
            fr.msgid = msgid;
            fr.len = plen;
            fr.seq = buf[i + 4u];
            fr.sysid = buf[i + 5u];
            fr.compid = buf[i + 6u];
            memcpy(fr.payload, &buf[i + HEADER_LEN], plen);
            on_frame(arg, &fr);
        }
        i += flen;
    }
    if (i > 0u) {
        memmove(f->buf, &f->buf[i], n - i);
        f->len = (uint16_t)(n - i);
    }
}

void rovfw_framer_feed(rovfw_framer_t *f, rovfw_health_t *h, const uint8_t *data, size_t len,
                       void (*on_frame)(void *arg, const rovfw_frame_t *frame), void *arg)
{
    size_t k;
    for (k = 0u; k < len; ++k) {
        /* a pending candidate is shorter than its frame (<= 280 B), so a byte always fits */
        f->buf[f->len++] = data[k];
        framer_scan(f, h, on_frame, arg);
    }
}

/* ------------------------------------------------------------------ decoding */

typedef struct {
    rovfw_t *fw;
    uint32_t now_ms;
} rx_ctx_t;

static void to_message(const rovfw_frame_t *fr, mavlink_message_t *msg)
{
    memset(msg, 0, sizeof *msg);
    msg->msgid = fr->msgid & 0xFFFFFFu;
    msg->len = fr->len;
    msg->sysid = fr->sysid;
    msg->compid = fr->compid;
    msg->seq = fr->seq;
    /* the zero tail of a trimmed MAVLink 2 payload is restored by the memset */
    memcpy(_MAV_PAYLOAD_NON_CONST(msg), fr->payload, fr->len);
}

static void on_topside_frame(void *arg, const rovfw_frame_t *fr)
{
    rx_ctx_t *rx = (rx_ctx_t *)arg;
    rovfw_t *fw = rx->fw;
    rovfw_health_t *h = &fw->health;
    mavlink_message_t msg;
    if (fr->sysid != fw->cfg.system_id || fr->compid != ROVFW_TOPSIDE_COMPONENT) {
        h->ignored_frames++;
        return;
    }
    if (fr->msgid == MAVLINK_MSG_ID_SERVO_OUTPUT_RAW) {
        mavlink_servo_output_raw_t s;
        uint16_t raw[16];
        uint8_t k;
        h->frames++;
        h->heard = true;
        to_message(fr, &msg);
        mavlink_msg_servo_output_raw_decode(&msg, &s);
        if (s.port != 0u) {
            h->invalid_frames++;
            return;
        }
        raw[0] = s.servo1_raw; raw[1] = s.servo2_raw; raw[2] = s.servo3_raw; raw[3] = s.servo4_raw;
        raw[4] = s.servo5_raw; raw[5] = s.servo6_raw; raw[6] = s.servo7_raw; raw[7] = s.servo8_raw;
        raw[8] = s.servo9_raw; raw[9] = s.servo10_raw; raw[10] = s.servo11_raw;
        raw[11] = s.servo12_raw; raw[12] = s.servo13_raw; raw[13] = s.servo14_raw;
        raw[14] = s.servo15_raw; raw[15] = s.servo16_raw;
        if (fw->have_cmd && s.time_usec == fw->cmd_usec && memcmp(raw, fw->cmd_raw, sizeof raw) == 0) {
            h->repeats++; /* a copy of the command just decoded: the topside sends each twice */
            return;
        }
        memcpy(fw->cmd_raw, raw, sizeof raw);
        fw->cmd_usec = s.time_usec;
        for (k = 0u; k < fw->cfg.output_count; ++k) {
            fw->cmd_us[k] = raw[k];
        }
        h->commands++;
        fw->have_cmd = true;
        fw->cmd_ms = rx->now_ms;
        fw->cmd_stamp_ms = (uint64_t)s.time_usec / 1000u;
        if (fw->sent_sample && fw->cmd_stamp_ms == (uint64_t)fw->sample_ms) {
            fw->answered = true;
        } else {
            h->unmatched_commands++;
        }
    } else if (fr->msgid == MAVLINK_MSG_ID_HEARTBEAT) {
        mavlink_heartbeat_t hb;
        h->frames++;
        h->heard = true;
        to_message(fr, &msg);
        mavlink_msg_heartbeat_decode(&msg, &hb);
        fw->have_hb = true;
        fw->hb_armed = (hb.base_mode & ARMED) != 0u;
        fw->hb_ms = rx->now_ms;
    } else {
        h->ignored_frames++;
    }
}

/* ------------------------------------------------------------------ state */

int rovfw_init(rovfw_t *fw, const rovfw_config_t *cfg)
{
    uint8_t k;
    memset(fw, 0, sizeof *fw);
    fw->cfg = *cfg;
    rovfw_framer_init(&fw->framer);
    if (cfg->output_count == 0u || cfg->output_count > ROVFW_MAX_OUTPUTS) {
        fw->cfg.output_count = ROVFW_MAX_OUTPUTS;
    }
    for (k = 0u; k < ROVFW_MAX_OUTPUTS; ++k) {
        fw->outputs_us[k] = cfg->neutral_us;
    }
    if (cfg->output_count == 0u || cfg->output_count > ROVFW_MAX_OUTPUTS) {
        return -1;
    }
    if (!(cfg->min_us < cfg->neutral_us && cfg->neutral_us < cfg->max_us)) {
        return -1;
    }
    if (cfg->watchdog_ms == 0u || cfg->heartbeat_timeout_ms == 0u) {
        return -1;
    }
    return 0;
}

void rovfw_receive(rovfw_t *fw, const uint8_t *data, size_t len, uint32_t now_ms)
{
    rx_ctx_t rx;
    rx.fw = fw;
    rx.now_ms = now_ms;
    rovfw_framer_feed(&fw->framer, &fw->health, data, len, on_topside_frame, &rx);
}

bool rovfw_answered(const rovfw_t *fw)
{
    return fw->answered;
}

static bool topside_armed(const rovfw_t *fw, uint32_t now_ms)
{
    /* unsigned difference: right across the 2^32 ms wrap */
    return fw->have_hb && fw->hb_armed && (uint32_t)(now_ms - fw->hb_ms) <= fw->cfg.heartbeat_timeout_ms;
}

static bool command_fresh(const rovfw_t *fw, uint32_t now_ms)
{
    return fw->have_cmd && (uint32_t)(now_ms - fw->cmd_ms) <= fw->cfg.watchdog_ms;
}

void rovfw_neutralise(rovfw_t *fw)
{
    uint8_t k;
    for (k = 0u; k < ROVFW_MAX_OUTPUTS; ++k) {
        fw->outputs_us[k] = fw->cfg.neutral_us;
    }
    fw->applying = false;
}

bool rovfw_update_outputs(rovfw_t *fw, uint32_t now_ms, bool lockstep)
{
    const rovfw_config_t *c = &fw->cfg;
    bool ok = fw->have_cmd && topside_armed(fw, now_ms) && command_fresh(fw, now_ms);
    uint8_t k;
    if (lockstep) {
        ok = ok && fw->answered;
    }
    if (ok) {
        for (k = 0u; k < c->output_count; ++k) {
            uint16_t raw = fw->cmd_us[k];
            uint16_t v = raw < c->min_us ? c->min_us : (raw > c->max_us ? c->max_us : raw);
            fw->outputs_us[k] = raw == 0u ? c->neutral_us : v; /* 0 = unused: never full reverse */
        }
        fw->applying = true;
    } else {
        if (fw->applying) {
            fw->health.watchdog_trips++;
        }
        rovfw_neutralise(fw);
    }
    return fw->applying;
}

/* ------------------------------------------------------------------ encoding */

/* Round half to even, as Python's round() (and rint() in the default rounding mode, which
 * avr-libc lacks); exact for |x| < 2^52, the identity beyond. */
static double round_even(double x)
{
    double f = floor(x);
    double d = x - f;
    if (d > 0.5) {
        return f + 1.0;
    }
    if (d < 0.5) {
        return f;
    }
    return fmod(f, 2.0) == 0.0 ? f : f + 1.0;
}

/* Round half to even and saturate into int16; non-finite → 0 (never NaN in a frame). */
static int16_t i16(double x)
{
    double r;
    if (!isfinite(x)) {
        return 0;
    }
    r = round_even(x);
    if (r < -32768.0) {
        return (int16_t)-32768;
    }
    if (r > 32767.0) {
        return (int16_t)32767;
    }
    return (int16_t)r;
}

static uint16_t sat16(uint32_t v)
{
    return v > 0xFFFFu ? (uint16_t)0xFFFFu : (uint16_t)v;
}

static size_t put(const mavlink_message_t *msg, uint8_t *out, size_t cap, size_t *n)
{
    uint8_t tmp[MAVLINK_MAX_PACKET_LEN];
    uint16_t len = mavlink_msg_to_send_buffer(tmp, msg);
    if (*n + len > cap) {
        return 0u;
    }
    memcpy(&out[*n], tmp, len);
    *n += len;
    return len;
}

/* A sample frame ROVFW_SAMPLE_COPIES times, the same bytes: the topside uses the first copy that
 * survives the tether and ignores the others. */
static size_t put_copies(const mavlink_message_t *msg, uint8_t *out, size_t cap, size_t *n)
{
    size_t len = put(msg, out, cap, n);
    uint8_t k;
    if (len == 0u) {
        return 0u;
    }
    for (k = 1u; k < ROVFW_SAMPLE_COPIES; ++k) {
        if (*n + len > cap) {
            return 0u;
        }
        memcpy(&out[*n], &out[*n - len], len);
        *n += len;
    }
    return len;
}

size_t rovfw_telemetry(rovfw_t *fw, const rovfw_power_t *p, uint8_t *out, size_t cap)
{
    mavlink_message_t msg;
    size_t n = 0u;
    uint8_t sys = fw->cfg.system_id;
    uint8_t armed = fw->applying ? (uint8_t)ARMED : 0u;
    uint8_t state = fw->applying ? (uint8_t)MAV_STATE_ACTIVE : (uint8_t)MAV_STATE_STANDBY;
    uint16_t volt_mv = 0xFFFFu;
    int16_t current_ca = -1;
    uint32_t health_ext = p->leak ? 0u : (uint32_t)MAV_SYS_STATUS_SENSOR_LEAK;
    if (isfinite(p->voltage_v)) {
        double mv = round_even(p->voltage_v * 1000.0);
        volt_mv = mv < 0.0 ? 0u : (mv > 65535.0 ? 0xFFFFu : (uint16_t)mv);
    }
    if (isfinite(p->current_a)) {
        current_ca = i16(p->current_a * 100.0);
    }
    mavlink_msg_heartbeat_pack_chan(sys, ROVFW_FIRMWARE_COMPONENT, MAVLINK_COMM_0, &msg,
                                    MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, armed, 0u, state);
    if (put(&msg, out, cap, &n) == 0u) {
        return 0u;
    }
    /* errors_comm: CRC errors, errors_count1: dropped bytes (topside → firmware, saturating);
     * errors_count2: the commands decoded, modulo 65536 (the topside's command-loss rate) */
    mavlink_msg_sys_status_pack_chan(sys, ROVFW_FIRMWARE_COMPONENT, MAVLINK_COMM_0, &msg, 0u, 0u, 0u,
                                     0u, volt_mv, current_ca, -1, 0u, sat16(fw->health.crc_errors),
                                     sat16(fw->health.dropped_bytes),
                                     (uint16_t)(fw->health.commands & 0xFFFFu), 0u, 0u,
                                     MAV_SYS_STATUS_SENSOR_LEAK, MAV_SYS_STATUS_SENSOR_LEAK, health_ext);
    if (put(&msg, out, cap, &n) == 0u) {
        return 0u;
    }
    return n;
}

size_t rovfw_sample(rovfw_t *fw, const rovfw_reading_t *r, const rovfw_power_t *p, uint8_t *out,
                    size_t cap)
{
    mavlink_message_t msg;
    size_t n = 0u;
    uint8_t sys = fw->cfg.system_id;
    uint32_t t = r->time_boot_ms;
    const double k_mg = 1000.0 / G0_M_S2; /* m/s² → mG */
    if (!fw->have_telemetry_due) {
        fw->have_telemetry_due = true;
        fw->next_telemetry_ms = t;
    }
    if ((int32_t)(t - fw->next_telemetry_ms) >= 0) { /* 1 Hz of sample time, before the sample */
        fw->next_telemetry_ms += ROVFW_TELEMETRY_PERIOD_MS;
        n = rovfw_telemetry(fw, p, out, cap);
        if (n == 0u) {
            return 0u;
        }
    }
    mavlink_msg_scaled_pressure_pack_chan(sys, ROVFW_FIRMWARE_COMPONENT, MAVLINK_COMM_0, &msg, t,
                                          (float)(r->pressure_pa / 100.0), 0.0f,
                                          i16(r->temperature_c * 100.0), 0);
    if (put_copies(&msg, out, cap, &n) == 0u) {
        return 0u;
    }
    if (r->has_position) {
        mavlink_msg_local_position_ned_pack_chan(sys, ROVFW_FIRMWARE_COMPONENT, MAVLINK_COMM_0, &msg, t,
                                                 (float)r->position_m[0], (float)r->position_m[1],
                                                 (float)r->position_m[2], 0.0f, 0.0f, 0.0f);
        if (put_copies(&msg, out, cap, &n) == 0u) {
            return 0u;
        }
    }
    mavlink_msg_scaled_imu_pack_chan(
        sys, ROVFW_FIRMWARE_COMPONENT, MAVLINK_COMM_0, &msg, t, i16(r->accel_m_s2[0] * k_mg),
        i16(r->accel_m_s2[1] * k_mg), i16(r->accel_m_s2[2] * k_mg), i16(r->gyro_rad_s[0] * 1000.0),
        i16(r->gyro_rad_s[1] * 1000.0), i16(r->gyro_rad_s[2] * 1000.0), i16(r->mag_gauss[0] * 1000.0),
        i16(r->mag_gauss[1] * 1000.0), i16(r->mag_gauss[2] * 1000.0), 0);
    if (put_copies(&msg, out, cap, &n) == 0u) { /* the IMU closes the sample */
        return 0u;
    }
    fw->sample_ms = t;
    fw->sent_sample = true;
    fw->answered = false;
    return n;
}

/* ------------------------------------------------------------------ real-time pace */

void rovfw_poll(rovfw_t *fw, const rovfw_hal_t *hal)
{
    uint8_t rx[64];
    size_t got;
    uint32_t now;
    while ((got = hal->serial_read(hal->ctx, rx, sizeof rx)) > 0u) {
        rovfw_receive(fw, rx, got, hal->millis(hal->ctx));
    }
    now = hal->millis(hal->ctx);
    /* the watchdog acts on every pass, not only on sample ticks */
    rovfw_update_outputs(fw, now, false);
    hal->pwm_write(hal->ctx, fw->outputs_us, fw->cfg.output_count);
    if ((int32_t)(now - fw->next_sample_ms) >= 0) {
        rovfw_reading_t r;
        rovfw_power_t p;
        fw->next_sample_ms += fw->cfg.sample_period_ms;
        if ((int32_t)(now - fw->next_sample_ms) >= 0) {
            fw->next_sample_ms = now + fw->cfg.sample_period_ms; /* fell behind: skip, never burst */
        }
        memset(&r, 0, sizeof r);
        if (hal->read_sensors(hal->ctx, &r)) {
            uint8_t out[ROVFW_SAMPLE_BUF];
            size_t n;
            r.time_boot_ms = now;
            hal->read_power(hal->ctx, &p);
            n = rovfw_sample(fw, &r, &p, out, sizeof out);
            if (n > 0u) {
                hal->serial_write(hal->ctx, out, n);
            }
        }
    }
}
