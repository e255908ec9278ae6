/* text_output.c: see text_output.h. */
#include "text_output.h"

#include <math.h>
#include <string.h>

#include "platform.h"

#define LINE_CAPACITY 200

static char line[LINE_CAPACITY + 2]; /* the line, its '\n' and NUL */
static int length;

static void put_char(char c)
{
    if (length < LINE_CAPACITY) {
        line[length++] = c;
    }
}

static void separate(void)
{
    if (length > 0) {
        put_char(' ');
    }
}

static void put_string(const char *text)
{
    while (*text != '\0') {
        put_char(*text++);
    }
}

void text_word(const char *word)
{
    separate();
    put_string(word);
}

static void put_digits(uint32_t value)
{
    char digits[10];
    int count = 0;
    do {
        digits[count++] = (char)('0' + value % 10u);
        value /= 10u;
    } while (value != 0u);
    while (count > 0) {
        put_char(digits[--count]);
    }
}

void text_uint(uint32_t value)
{
    separate();
    put_digits(value);
}

void text_int(int32_t value)
{
    separate();
    if (value < 0) {
        put_char('-');
        put_digits(0u - (uint32_t)value);
    } else {
        put_digits((uint32_t)value);
    }
}

static void put_hex8(uint32_t value)
{
    static const char hex[] = "0123456789abcdef";
    for (int shift = 28; shift >= 0; shift -= 4) {
        put_char(hex[(value >> shift) & 0xFu]);
    }
}

void text_hex(uint32_t value)
{
    separate();
    put_char('0');
    put_char('x');
    put_hex8(value);
}

uint32_t float_bits(float value)
{
    uint32_t bits;
    memcpy(&bits, &value, sizeof bits);
    return bits;
}

void text_float_bits(float value)
{
    separate();
    put_hex8(float_bits(value));
}

void text_float_decimal(float value)
{
    separate();
    if (isnan(value)) {
        put_string("nan");
        return;
    }
    if (value < 0.0f) {
        put_char('-');
        value = -value;
    }
    if (isinf(value)) {
        put_string("inf");
        return;
    }
    /* value = mantissa * 10^exponent with 1 <= mantissa < 10 (float steps: display only). */
    int exponent = 0;
    if (value != 0.0f) {
        while (value >= 10.0f) {
            value /= 10.0f;
            ++exponent;
        }
        while (value < 1.0f) {
            value *= 10.0f;
            --exponent;
        }
    }
    uint32_t scaled = (uint32_t)(value * 100000.0f + 0.5f); /* 6 significant digits */
    if (scaled >= 1000000u) {
        scaled /= 10u;
        ++exponent;
    }
    put_char((char)('0' + scaled / 100000u));
    put_char('.');
    for (uint32_t unit = 10000u; unit > 0u; unit /= 10u) {
        put_char((char)('0' + (scaled / unit) % 10u));
    }
    put_char('e');
    put_char(exponent < 0 ? '-' : '+');
    put_digits((uint32_t)(exponent < 0 ? -exponent : exponent));
}

void text_line_end(void)
{
    line[length++] = '\n';
    line[length] = '\0';
    platform_write(line);
    length = 0;
}
