/*
 * rovfw-host: the C firmware on a POSIX host, for firmware-in-the-loop (docs/firmware.md).
 *
 * The tether is a serial device or pty (--serial PATH), or an inherited tty fd (--serial-fd
 * FD, the master of a pty the plant made for autopilot-sitl --link pty:PATH). The sensors
 * and ESCs are the Python plant (autopilot-sitl --hil, sitl/hil.py) over UDP on loopback, in
 * lockstep with the
 * firmware's sample clock, as ArduPilot's JSON SITL: the firmware sends the PWM for period
 * k-1 → k and asks for sample k; the plant advances exactly one period with that PWM and
 * answers with the readings of sample k. Datagrams are fixed little-endian structs:
 *
 *   firmware → plant (48 B): "RFWP", u32 type (1 step, 2 bye), u32 k, u8 applying,
 *                            u8 count, u16 0, u16 pwm_us[16]
 *   plant → firmware (144 B): "RPLT", u32 k, u32 time_boot_ms, u32 flags (1 position,
 *                            2 leak, 4 stop), f64 pressure_pa, temperature_c, accel[3],
 *                            gyro[3], mag[3], position[3], battery_v, current_a
 *
 * The lockstep is the one of sitl/firmware.py: wait until the topside has been heard, send
 * sample k, wait up to watchdog_s of wall time for the SERVO_OUTPUT_RAW stamped with it,
 * choose the outputs (the watchdog, on CLOCK_MONOTONIC), step the plant, repeat.
 */
#define _POSIX_C_SOURCE 200809L

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "rovfw.h"

#define REQ_LEN 48u
#define REPLY_LEN 144u
#define REQ_STEP 1u
#define REQ_BYE 2u
#define FLAG_POSITION 1u
#define FLAG_LEAK 2u
#define FLAG_STOP 4u
#define PLANT_TIMEOUT_MS 5000

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static uint32_t now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000u + (uint64_t)ts.tv_nsec / 1000000u);
}

typedef struct {
    int serial_fd;
    int plant_fd;
    bool eof;
    uint32_t samples, lockstep_timeouts, commanded, neutral;
} host_t;

/* ------------------------------------------------------------------ serial */

static int open_serial(const char *path)
{
    struct termios t;
    int fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd < 0) {
        return -1;
    }
    if (tcgetattr(fd, &t) == 0) { /* raw 8N1; a pty ignores the baud */
        t.c_iflag &= (tcflag_t) ~(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
        t.c_oflag &= (tcflag_t)~OPOST;
        t.c_lflag &= (tcflag_t) ~(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
        t.c_cflag &= (tcflag_t) ~(CSIZE | PARENB);
        t.c_cflag |= CS8 | CLOCAL | CREAD;
        t.c_cc[VMIN] = 1;
        t.c_cc[VTIME] = 0;
        cfsetispeed(&t, B115200);
        cfsetospeed(&t, B115200);
        (void)tcsetattr(fd, TCSANOW, &t);
    }
    return fd;
}

/* Read what is there into the core; wait at most timeout_ms for it. */
static void pump_serial(host_t *h, rovfw_t *fw, int timeout_ms)
{
    struct pollfd p;
    uint8_t buf[512];
    ssize_t got;
    p.fd = h->serial_fd;
    p.events = POLLIN;
    p.revents = 0;
    if (poll(&p, 1, timeout_ms) <= 0) {
        return; /* timeout, or EINTR (a signal: the caller checks g_stop) */
    }
    got = read(h->serial_fd, buf, sizeof buf);
    if (got > 0) {
        rovfw_receive(fw, buf, (size_t)got, now_ms());
    } else if (got == 0 || (errno != EAGAIN && errno != EINTR)) {
        h->eof = true; /* the topside hung up (EOF, or EIO on a pty whose master closed) */
    }
}

/* Whole write (lockstep: the topside reads every sample); false when the link is gone. */
static bool write_serial(host_t *h, const uint8_t *data, size_t len, int limit_ms)
{
    size_t done = 0u;
    uint32_t t0 = now_ms();
    while (done < len) {
        struct pollfd p;
        ssize_t n;
        int wait_ms = -1;
        if (g_stop) {
            return false;
        }
        if (limit_ms >= 0) {
            int32_t left = (int32_t)limit_ms - (int32_t)(now_ms() - t0);
            if (left <= 0) {
                return false;
            }
            wait_ms = (int)left;
        }
        p.fd = h->serial_fd;
        p.events = POLLOUT;
        p.revents = 0;
        if (poll(&p, 1, wait_ms) < 0) {
            if (errno == EINTR) {
                continue;
            }
            return false;
        }
        if (p.revents & (POLLHUP | POLLERR)) {
            h->eof = true;
            return false;
        }
        n = write(h->serial_fd, data + done, len - done);
        if (n > 0) {
            done += (size_t)n;
        } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
            h->eof = true;
            return false;
        }
    }
    return true;
}

/* ------------------------------------------------------------------ plant */

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static double get_f64(const uint8_t *p)
{
    uint64_t u = 0u;
    double d;
    int k;
    for (k = 7; k >= 0; --k) {
        u = (u << 8) | p[k];
    }
    memcpy(&d, &u, sizeof d);
    return d;
}

static bool send_plant(host_t *h, uint32_t type, uint32_t k, const rovfw_t *fw)
{
    uint8_t req[REQ_LEN];
    uint8_t i;
    memset(req, 0, sizeof req);
    memcpy(req, "RFWP", 4);
    put_u32(&req[4], type);
    put_u32(&req[8], k);
    req[12] = fw->applying ? 1u : 0u;
    req[13] = fw->cfg.output_count;
    for (i = 0u; i < ROVFW_MAX_OUTPUTS; ++i) {
        uint16_t v = i < fw->cfg.output_count ? fw->outputs_us[i] : 0u;
        req[16u + 2u * i] = (uint8_t)v;
        req[17u + 2u * i] = (uint8_t)(v >> 8);
    }
    return send(h->plant_fd, req, sizeof req, 0) == (ssize_t)sizeof req;
}

/* 1: a reading; 0: the plant says stop (duration reached); -1: the plant is gone. */
static int recv_plant(host_t *h, uint32_t k, rovfw_reading_t *r, rovfw_power_t *pw)
{
    uint8_t rep[REPLY_LEN + 1u];
    uint32_t t0 = now_ms();
    for (;;) {
        struct pollfd p;
        ssize_t n;
        int32_t left = PLANT_TIMEOUT_MS - (int32_t)(now_ms() - t0);
        uint32_t flags;
        int j;
        if (left <= 0) {
            return -1;
        }
        p.fd = h->plant_fd;
        p.events = POLLIN;
        p.revents = 0;
        if (poll(&p, 1, (int)left) <= 0) {
            if (g_stop) {
                return 0;
            }
            continue;
        }
        n = recv(h->plant_fd, rep, sizeof rep, 0);
        if (n < 0 && (errno == EINTR || errno == EAGAIN)) {
            continue;
        }
        if (n < 0) {
            return -1; /* ECONNREFUSED: nobody at the plant's port */
        }
        if (n != (ssize_t)REPLY_LEN || memcmp(rep, "RPLT", 4) != 0 || get_u32(&rep[4]) != k) {
            continue; /* not the answer to this request */
        }
        flags = get_u32(&rep[12]);
        if (flags & FLAG_STOP) {
            return 0;
        }
        memset(r, 0, sizeof *r);
        r->time_boot_ms = get_u32(&rep[8]);
        r->pressure_pa = get_f64(&rep[16]);
        r->temperature_c = get_f64(&rep[24]);
        for (j = 0; j < 3; ++j) {
            r->accel_m_s2[j] = get_f64(&rep[32 + 8 * j]);
            r->gyro_rad_s[j] = get_f64(&rep[56 + 8 * j]);
            r->mag_gauss[j] = get_f64(&rep[80 + 8 * j]);
            r->position_m[j] = get_f64(&rep[104 + 8 * j]);
        }
        r->has_position = (flags & FLAG_POSITION) != 0u;
        pw->voltage_v = get_f64(&rep[128]);
        pw->current_a = get_f64(&rep[136]);
        pw->leak = (flags & FLAG_LEAK) != 0u;
        return 1;
    }
}

static int open_plant(const char *url)
{
    /* udp:HOST:PORT, an IPv4 address */
    char host[64];
    const char *colon;
    struct sockaddr_in a;
    int fd;
    long port;
    if (strncmp(url, "udp:", 4) != 0 || (colon = strrchr(url + 4, ':')) == NULL ||
        (size_t)(colon - (url + 4)) >= sizeof host) {
        return -2;
    }
    memcpy(host, url + 4, (size_t)(colon - (url + 4)));
    host[colon - (url + 4)] = '\0';
    port = strtol(colon + 1, NULL, 10);
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    if (port <= 0 || port > 65535 || inet_pton(AF_INET, host, &a.sin_addr) != 1) {
        return -2;
    }
    fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof a) != 0) {
        return -1;
    }
    return fd;
}

/* ------------------------------------------------------------------ main */

static void usage(void)
{
    fprintf(stderr, "usage: rovfw-host --serial PATH|--serial-fd FD --plant udp:127.0.0.1:PORT [--outputs N] "
                    "[--rate-hz HZ] [--watchdog-s S] [--system-id ID] [--pwm MIN,NEUTRAL,MAX]\n");
}

static bool parse_num(const char *s, double lo, double hi, double *out)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end != '\0' || !(v >= lo && v <= hi)) {
        return false;
    }
    *out = v;
    return true;
}

int main(int argc, char **argv)
{
    const char *serial = NULL, *plant = NULL;
    double outputs = 6, rate_hz = 20.0, watchdog_s = 0.5, sysid = 1, serial_fd = -1;
    unsigned pmin = 1100, pneu = 1500, pmax = 1900;
    rovfw_config_t cfg;
    static rovfw_t fw; /* static: no large object on the stack */
    host_t h;
    struct sigaction sa;
    rovfw_reading_t r;
    rovfw_power_t pw;
    uint32_t k = 0u;
    const char *reason = "stopped";
    int rc = 0, got, i;
    static uint8_t out[ROVFW_SAMPLE_BUF];
    size_t n;

    for (i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        bool ok = v != NULL;
        if (ok && strcmp(a, "--serial") == 0) {
            serial = v;
        } else if (ok && strcmp(a, "--serial-fd") == 0) {
            ok = parse_num(v, 0, 65535, &serial_fd);
        } else if (ok && strcmp(a, "--plant") == 0) {
            plant = v;
        } else if (ok && strcmp(a, "--outputs") == 0) {
            ok = parse_num(v, 1, ROVFW_MAX_OUTPUTS, &outputs);
        } else if (ok && strcmp(a, "--rate-hz") == 0) {
            ok = parse_num(v, 0.1, 1000.0, &rate_hz);
        } else if (ok && strcmp(a, "--watchdog-s") == 0) {
            ok = parse_num(v, 0.001, 60.0, &watchdog_s);
        } else if (ok && strcmp(a, "--system-id") == 0) {
            ok = parse_num(v, 1, 255, &sysid);
        } else if (ok && strcmp(a, "--pwm") == 0) {
            ok = sscanf(v, "%u,%u,%u", &pmin, &pneu, &pmax) == 3 && pmax <= 3000u;
        } else {
            ok = false;
        }
        if (!ok) {
            fprintf(stderr, "rovfw-host: bad argument %s\n", a);
            usage();
            return 2;
        }
        ++i;
    }
    if ((serial == NULL && serial_fd < 0) || plant == NULL) {
        usage();
        return 2;
    }
    memset(&cfg, 0, sizeof cfg);
    cfg.system_id = (uint8_t)sysid;
    cfg.output_count = (uint8_t)outputs;
    cfg.min_us = (uint16_t)pmin;
    cfg.neutral_us = (uint16_t)pneu;
    cfg.max_us = (uint16_t)pmax;
    cfg.watchdog_ms = (uint32_t)lround(watchdog_s * 1000.0);
    cfg.heartbeat_timeout_ms = ROVFW_HEARTBEAT_TIMEOUT_MS;
    cfg.sample_period_ms = (uint32_t)lround(1000.0 / rate_hz);
    if (rovfw_init(&fw, &cfg) != 0) {
        fprintf(stderr, "rovfw-host: bad configuration (expected min < neutral < max)\n");
        return 2;
    }

    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: poll() returns EINTR */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    memset(&h, 0, sizeof h);
    pw.voltage_v = NAN; /* until the first reading */
    pw.current_a = NAN;
    pw.leak = false;
    h.plant_fd = open_plant(plant);
    if (h.plant_fd == -2) {
        fprintf(stderr, "rovfw-host: --plant: expected udp:IPV4:PORT, got %s\n", plant);
        return 2;
    }
    if (h.plant_fd < 0) {
        perror("rovfw-host: plant socket");
        return 1;
    }
    if (serial == NULL) { /* an inherited tty fd, e.g. the master of the plant's pty */
        h.serial_fd = (int)serial_fd;
        serial = "an inherited fd";
        if (fcntl(h.serial_fd, F_SETFL, fcntl(h.serial_fd, F_GETFL) | O_NONBLOCK) != 0) {
            fprintf(stderr, "rovfw-host: --serial-fd %d: %s\n", h.serial_fd, strerror(errno));
            return 1;
        }
    } else {
        h.serial_fd = open_serial(serial);
    }
    if (h.serial_fd < 0) {
        fprintf(stderr, "rovfw-host: cannot open %s: %s\n", serial, strerror(errno));
        return 1;
    }
    fprintf(stderr, "rovfw-host: serial %s, plant %s, %u outputs, %g Hz, watchdog %g s\n", serial,
            plant, (unsigned)cfg.output_count, rate_hz, watchdog_s);

    /* sample 0 waits until the topside has been heard (it may open its end later) */
    while (!fw.health.heard && !g_stop && !h.eof) {
        pump_serial(&h, &fw, 1000);
    }
    got = g_stop || h.eof ? 0 : (send_plant(&h, REQ_STEP, 0u, &fw) ? recv_plant(&h, 0u, &r, &pw) : -1);
    while (got == 1) {
        uint32_t deadline;
        n = rovfw_sample(&fw, &r, &pw, out, sizeof out);
        h.samples++;
        if (!write_serial(&h, out, n, -1)) {
            break;
        }
        deadline = now_ms() + cfg.watchdog_ms;
        while (!rovfw_answered(&fw) && !g_stop && !h.eof) {
            int32_t left = (int32_t)(deadline - now_ms());
            if (left <= 0) {
                break;
            }
            pump_serial(&h, &fw, (int)left);
        }
        if (g_stop || h.eof) {
            break;
        }
        if (!rovfw_answered(&fw)) {
            h.lockstep_timeouts++;
        }
        if (rovfw_update_outputs(&fw, now_ms(), true)) {
            h.commanded++;
        } else {
            h.neutral++;
        }
        ++k;
        got = send_plant(&h, REQ_STEP, k, &fw) ? recv_plant(&h, k, &r, &pw) : -1;
    }
    if (got == -1) {
        fprintf(stderr, "rovfw-host: the plant stopped answering\n");
        reason = "plant lost";
        rc = 1;
    } else if (h.eof) {
        reason = "eof";
    } else if (got == 0 && !g_stop) {
        reason = "duration";
    }
    /* every fault path and shutdown: outputs neutral, the plant told, a last disarmed heartbeat */
    rovfw_neutralise(&fw);
    (void)send_plant(&h, REQ_BYE, k, &fw);
    if (!h.eof) {
        n = rovfw_telemetry(&fw, &pw, out, sizeof out);
        g_stop = 0;
        (void)write_serial(&h, out, n, 200);
    }
    close(h.serial_fd);
    close(h.plant_fd);
    fprintf(stderr,
            "rovfw-host: %s: %lu samples, %lu commands, %lu commanded and %lu neutral periods, "
            "%lu watchdog trips, %lu lockstep timeouts, %lu CRC errors, %lu dropped bytes\n",
            reason, (unsigned long)h.samples, (unsigned long)fw.health.commands,
            (unsigned long)h.commanded, (unsigned long)h.neutral, (unsigned long)fw.health.watchdog_trips,
            (unsigned long)h.lockstep_timeouts, (unsigned long)fw.health.crc_errors,
            (unsigned long)fw.health.dropped_bytes);
    return rc;
}
