/*
 * The HAL of the Arduino Mega 2560 port: the five things rovfw needs from a board
 * (rovfw_hal_t), on bare avr-libc (no Arduino core).
 */
#include "hal_mega.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <math.h>
#include <string.h>

#include "board.h"
#include "mpu9250.h"
#include "ms5803.h"
#include "twi.h"

#define MS5803_ADDR 0x76u
#define RX_SIZE 256u /* > one 20 Hz period of commands and heartbeats at 115200 baud */
#define TX_SIZE 512u /* > one sample with telemetry (≈ 180 B) */
#define PWM_TICKS_PER_US 2u /* prescaler 8 at 16 MHz */
#define PWM_TOP ((uint16_t)(2000000UL / ROVFW_ESC_HZ - 1UL))

static volatile uint32_t g_ms;
static volatile uint8_t g_rx[RX_SIZE];
static volatile uint8_t g_rx_head, g_rx_tail; /* 8-bit indices: RX_SIZE is 256 */
static volatile uint8_t g_tx[TX_SIZE];
static volatile uint16_t g_tx_head, g_tx_tail;
static volatile uint32_t g_tx_dropped;
static ms5803_t g_baro;
static mpu9250_t g_imu;
static bool g_baro_ok;

/* ------------------------------------------------------------------ clock: Timer0, 1 kHz */

ISR(TIMER0_COMPA_vect)
{
    g_ms++;
}

static uint32_t hal_millis(void *ctx)
{
    uint32_t ms;
    uint8_t sreg = SREG;
    (void)ctx;
    cli();
    ms = g_ms;
    SREG = sreg;
    return ms;
}

/* ------------------------------------------------------------------ tether: USART1 + RS-485 */

ISR(USART1_RX_vect)
{
    uint8_t b = UDR1;
    uint8_t next = (uint8_t)(g_rx_head + 1u);
    if (next != g_rx_tail) { /* a full buffer drops: the framer counts what it lost */
        g_rx[g_rx_head] = b;
        g_rx_head = next;
    }
}

ISR(USART1_UDRE_vect)
{
    if (g_tx_tail == g_tx_head) {
        UCSR1B = (uint8_t)(UCSR1B & ~(1u << UDRIE1));
        return;
    }
    UDR1 = g_tx[g_tx_tail];
    g_tx_tail = (uint16_t)((g_tx_tail + 1u) % TX_SIZE);
}

ISR(USART1_TX_vect)
{
    if (g_tx_tail == g_tx_head) {
        PORTG = (uint8_t)(PORTG & ~(1u << PG5)); /* last bit out: release the RS-485 bus */
    }
}

static size_t hal_serial_read(void *ctx, uint8_t *buf, size_t cap)
{
    size_t n = 0u;
    (void)ctx;
    while (n < cap && g_rx_tail != g_rx_head) {
        buf[n++] = g_rx[g_rx_tail];
        g_rx_tail = (uint8_t)(g_rx_tail + 1u);
    }
    return n;
}

static void hal_serial_write(void *ctx, const uint8_t *buf, size_t len)
{
    size_t k;
    (void)ctx;
    PORTG = (uint8_t)(PORTG | (1u << PG5)); /* drive the RS-485 bus */
    for (k = 0u; k < len; ++k) {
        uint16_t next = (uint16_t)((g_tx_head + 1u) % TX_SIZE);
        if (next == g_tx_tail) {
            g_tx_dropped += (uint32_t)(len - k); /* never block the loop: the watchdog lives there */
            break;
        }
        g_tx[g_tx_head] = buf[k];
        g_tx_head = next;
    }
    UCSR1B = (uint8_t)(UCSR1B | (1u << UDRIE1));
}

uint32_t hal_mega_tx_dropped(void)
{
    uint32_t v;
    uint8_t sreg = SREG;
    cli();
    v = g_tx_dropped;
    SREG = sreg;
    return v;
}

/* ------------------------------------------------------------------ ESCs: Timer1 and Timer3 */

static void hal_pwm_write(void *ctx, const uint16_t *us, uint8_t count)
{
    uint16_t t[6];
    uint8_t k;
    (void)ctx;
    for (k = 0u; k < 6u; ++k) {
        uint16_t v = k < count ? us[k] : ROVFW_NEUTRAL_US;
        t[k] = (uint16_t)(v * PWM_TICKS_PER_US); /* the core has clamped v to [min, max] */
    }
    OCR1A = t[0];
    OCR1B = t[1];
    OCR1C = t[2];
    OCR3A = t[3];
    OCR3B = t[4];
    OCR3C = t[5];
}

static void pwm_init(void)
{
    uint16_t neutral = (uint16_t)(ROVFW_NEUTRAL_US * PWM_TICKS_PER_US);
    /* fast PWM, TOP = ICRn (mode 14), non-inverting on A, B, C, prescaler 8 */
    OCR1A = OCR1B = OCR1C = neutral;
    OCR3A = OCR3B = OCR3C = neutral;
    ICR1 = PWM_TOP;
    ICR3 = PWM_TOP;
    TCCR1A = (uint8_t)((1u << COM1A1) | (1u << COM1B1) | (1u << COM1C1) | (1u << WGM11));
    TCCR1B = (uint8_t)((1u << WGM13) | (1u << WGM12) | (1u << CS11));
    TCCR3A = (uint8_t)((1u << COM3A1) | (1u << COM3B1) | (1u << COM3C1) | (1u << WGM31));
    TCCR3B = (uint8_t)((1u << WGM33) | (1u << WGM32) | (1u << CS31));
    DDRB = (uint8_t)(DDRB | (1u << PB5) | (1u << PB6) | (1u << PB7)); /* pins 11, 12, 13 */
    DDRE = (uint8_t)(DDRE | (1u << PE3) | (1u << PE4) | (1u << PE5)); /* pins 5, 2, 3 */
}

/* ------------------------------------------------------------------ sensors and power */

static uint16_t adc_read(uint8_t channel)
{
    ADMUX = (uint8_t)((1u << REFS0) | (channel & 0x07u)); /* AVcc reference */
    ADCSRB = (uint8_t)(ADCSRB & ~(1u << MUX5));
    ADCSRA = (uint8_t)(ADCSRA | (1u << ADSC));
    while (ADCSRA & (1u << ADSC)) {
    }
    return ADC;
}

static bool hal_read_sensors(void *ctx, rovfw_reading_t *r)
{
    (void)ctx;
    if (!g_baro_ok || !g_baro.valid) {
        return false; /* no depth, no sample: the topside sees the gap */
    }
    if (!mpu9250_read(&g_imu, r->accel_m_s2, r->gyro_rad_s, r->mag_gauss)) {
        return false;
    }
    r->pressure_pa = g_baro.pressure_pa;
    r->temperature_c = g_baro.temperature_c;
    r->has_position = false; /* no position sensor on this board */
    return true;
}

static void hal_read_power(void *ctx, rovfw_power_t *p)
{
    (void)ctx;
    p->voltage_v = (double)adc_read(0u) * ROVFW_BATTERY_V_PER_COUNT;
#if ROVFW_HAVE_CURRENT
    p->current_a = ((double)adc_read(1u) - ROVFW_CURRENT_ZERO_COUNTS) * ROVFW_CURRENT_A_PER_COUNT;
#else
    p->current_a = NAN;
#endif
    p->leak = (PINA & (1u << PA0)) != 0u;
}

void hal_mega_poll(void)
{
    if (g_baro_ok && !ms5803_poll(&g_baro, MS5803_ADDR, hal_millis(NULL))) {
        g_baro.valid = false; /* a bus error: no samples until a conversion succeeds again */
    }
}

void hal_mega_init(rovfw_hal_t *hal)
{
    cli();
    pwm_init(); /* first: the ESCs see neutral from the first pulse */
    /* Timer0: CTC, prescaler 64, 250 counts → 1 kHz */
    TCCR0A = (uint8_t)(1u << WGM01);
    TCCR0B = (uint8_t)((1u << CS01) | (1u << CS00));
    OCR0A = 249u;
    TIMSK0 = (uint8_t)(1u << OCIE0A);
    /* USART1 8N1, U2X */
    UBRR1 = ROVFW_TETHER_BAUD_UBRR;
    UCSR1A = (uint8_t)(1u << U2X1);
    UCSR1C = (uint8_t)((1u << UCSZ11) | (1u << UCSZ10));
    UCSR1B = (uint8_t)((1u << RXEN1) | (1u << TXEN1) | (1u << RXCIE1) | (1u << TXCIE1));
    DDRG = (uint8_t)(DDRG | (1u << PG5));     /* RS-485 DE/RE, low = receive */
    DDRA = (uint8_t)(DDRA & ~(1u << PA0));    /* leak input */
    ADCSRA = (uint8_t)((1u << ADEN) | (1u << ADPS2) | (1u << ADPS1) | (1u << ADPS0)); /* 125 kHz */
    sei();
    twi_init(400000UL);
    g_baro_ok = ms5803_init(&g_baro, MS5803_ADDR);
    (void)mpu9250_init(&g_imu);
    memset(hal, 0, sizeof *hal);
    hal->serial_read = hal_serial_read;
    hal->serial_write = hal_serial_write;
    hal->millis = hal_millis;
    hal->pwm_write = hal_pwm_write;
    hal->read_sensors = hal_read_sensors;
    hal->read_power = hal_read_power;
}
