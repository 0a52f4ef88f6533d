/*
 * rovfw: the vehicle end of the firmware link (docs/firmware-link.md), portable C99.
 *
 * Sans-IO, like sitl/firmware.py's FirmwareEmulator: the core is fed bytes and the time
 * (a monotonic millisecond clock, for the watchdogs) and says what to send and which PWM
 * the ESCs get. No dynamic allocation, no OS, no globals of its own (the generated MAVLink
 * helpers keep one channel status, MAVLINK_COMM_0, for the sequence number).
 *
 * A port either drives the sans-IO calls itself (the host port's lockstep) or calls
 * rovfw_poll() from its main loop with a rovfw_hal_t (the embedded ports' real time).
 */
#ifndef ROVFW_H
#define ROVFW_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define ROVFW_MAX_OUTPUTS 16u
#define ROVFW_FIRMWARE_COMPONENT 158u /* MAV_COMP_ID_PERIPHERAL */
#define ROVFW_TOPSIDE_COMPONENT 1u    /* MAV_COMP_ID_AUTOPILOT1 */
#define ROVFW_HEARTBEAT_TIMEOUT_MS 3000u
#define ROVFW_TELEMETRY_PERIOD_MS 1000u
/* MAVLink 2: 10 header + 255 payload + 2 CRC + 13 signature */
#define ROVFW_MAX_FRAME 280u
/* Each frame of a sample goes this many times, back to back (docs/firmware-link.md) */
#define ROVFW_SAMPLE_COPIES 2u
/* Worst case of one rovfw_sample(): HEARTBEAT + SYS_STATUS (21 + 55) + the 3 sample frames
 * (30 + 40 + 36), untrimmed, each ROVFW_SAMPLE_COPIES times: 288 bytes */
#define ROVFW_SAMPLE_BUF 320u

typedef struct {
    uint8_t system_id;    /* vehicle system id (1 by default) */
    uint8_t output_count; /* thrusters driven, 1..16 */
    uint16_t min_us, neutral_us, max_us;
    uint32_t watchdog_ms;          /* no SERVO_OUTPUT_RAW for longer → neutral */
    uint32_t heartbeat_timeout_ms; /* no armed topside HEARTBEAT for longer → neutral (3000) */
    uint32_t sample_period_ms;     /* 1000 / sample_rate_hz (rovfw_poll only) */
} rovfw_config_t;

/* One sample of every sensor, SI units (what the HAL's read_sensors fills in). */
typedef struct {
    uint32_t time_boot_ms;
    double pressure_pa, temperature_c;
    double accel_m_s2[3]; /* specific force, body FRD: (0, 0, -g) level at rest */
    double gyro_rad_s[3];
    double mag_gauss[3];
    bool has_position; /* a LOCAL_POSITION_NED fix is due with this sample */
    double position_m[3];
} rovfw_reading_t;

typedef struct {
    double voltage_v; /* non-finite: not measured */
    double current_a; /* non-finite: not measured (-1 on the wire) */
    bool leak;
} rovfw_power_t;

/* LinkHealth of firmware_bridge/link.py, firmware side */
typedef struct {
    uint32_t frames, ignored_frames, invalid_frames;
    uint32_t crc_errors;    /* once per damaged stretch */
    uint32_t dropped_bytes; /* bytes not in any good frame */
    uint32_t commands;      /* SERVO_OUTPUT_RAW from the topside, repeats not counted */
    uint32_t repeats;       /* copies of the last command (same time_usec and values) ignored */
    uint32_t unmatched_commands;
    uint32_t watchdog_trips;
    bool heard; /* a good frame from the topside has arrived */
} rovfw_health_t;

typedef struct {
    uint8_t buf[ROVFW_MAX_FRAME + 1u];
    uint16_t len;
    bool resyncing;
} rovfw_framer_t;

/* A decoded frame (the framer's output) */
typedef struct {
    uint32_t msgid;
    uint8_t sysid, compid, seq, len;
    uint8_t payload[255];
} rovfw_frame_t;

typedef struct {
    rovfw_config_t cfg;
    rovfw_health_t health;
    rovfw_framer_t framer;
    uint16_t cmd_us[ROVFW_MAX_OUTPUTS];
    uint16_t cmd_raw[ROVFW_MAX_OUTPUTS]; /* all 16 values of the last command, to spot its copy */
    uint32_t cmd_usec;                   /* its time_usec */
    bool have_cmd;
    uint32_t cmd_ms;       /* now_ms of the last command */
    uint64_t cmd_stamp_ms; /* its time_usec / 1000 */
    bool hb_armed, have_hb;
    uint32_t hb_ms;
    uint32_t sample_ms; /* time_boot_ms of the last sample sent */
    bool sent_sample, answered;
    bool have_telemetry_due;
    uint32_t next_telemetry_ms;
    uint32_t next_sample_ms; /* rovfw_poll */
    uint16_t outputs_us[ROVFW_MAX_OUTPUTS];
    bool applying; /* outputs come from commands: SAFETY_ARMED in our HEARTBEAT */
} rovfw_t;

/* The hardware abstraction: the only thing a port implements (for rovfw_poll). */
typedef struct {
    void *ctx;
    /* non-blocking: up to cap bytes received from the tether, 0 if none */
    size_t (*serial_read)(void *ctx, uint8_t *buf, size_t cap);
    /* queue len bytes to the tether (a full UART buffer drops, never blocks the loop) */
    void (*serial_write)(void *ctx, const uint8_t *buf, size_t len);
    uint32_t (*millis)(void *ctx); /* monotonic, wraps at 2^32 */
    void (*pwm_write)(void *ctx, const uint16_t *us, uint8_t count);
    /* false: a sensor failed this sample (the sample is not sent) */
    bool (*read_sensors)(void *ctx, rovfw_reading_t *out);
    void (*read_power)(void *ctx, rovfw_power_t *out);
} rovfw_hal_t;

/* 0 on success, -1 for an inconsistent configuration (outputs are then still neutral). */
int rovfw_init(rovfw_t *fw, const rovfw_config_t *cfg);

/* Bytes from the topside, any chunking; never fails on bad bytes. */
void rovfw_receive(rovfw_t *fw, const uint8_t *data, size_t len, uint32_t now_ms);

/* True once the command stamped with the last sample sent has arrived (lockstep). */
bool rovfw_answered(const rovfw_t *fw);

/* Choose the PWM for the coming period (the watchdog): fills fw->outputs_us and returns
 * fw->applying. lockstep: only the answer to the last sample counts. */
bool rovfw_update_outputs(rovfw_t *fw, uint32_t now_ms, bool lockstep);

/* Every output neutral now (shutdown, faults). */
void rovfw_neutralise(rovfw_t *fw);

/* Frames of one sample into out: [HEARTBEAT, SYS_STATUS when due], SCALED_PRESSURE,
 * [LOCAL_POSITION_NED], SCALED_IMU, each sample frame ROVFW_SAMPLE_COPIES times in a row (the
 * same bytes). Returns the byte count (0 if cap is too small). */
size_t rovfw_sample(rovfw_t *fw, const rovfw_reading_t *r, const rovfw_power_t *p, uint8_t *out,
                    size_t cap);

/* HEARTBEAT (armed = applying) and SYS_STATUS (battery, leak, CRC errors, dropped bytes). */
size_t rovfw_telemetry(rovfw_t *fw, const rovfw_power_t *p, uint8_t *out, size_t cap);

/* Real-time pace for a main loop: read the serial, and every sample period update the
 * outputs, write the PWM, read the sensors and send the sample. Call as often as possible. */
void rovfw_poll(rovfw_t *fw, const rovfw_hal_t *hal);

/* The framer alone (the fuzz harness): feed bytes, get verified frames through on_frame. */
void rovfw_framer_init(rovfw_framer_t *f);
void rovfw_framer_feed(rovfw_framer_t *f, rovfw_health_t *h, const uint8_t *data, size_t len,
                       void (*on_frame)(void *arg, const rovfw_frame_t *frame), void *arg);

#endif /* ROVFW_H */
