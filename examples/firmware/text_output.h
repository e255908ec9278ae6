/*
 * text_output.h: line-oriented console output without stdio (the firmware has no printf).
 * Items are appended to a line buffer, separated by spaces; text_line_end() writes the line
 * with one platform_write. Floats are written as their IEEE-754 bits in 8 hex digits (exact,
 * parsed by attitude_nmpc.target.build) or, for people, in %.6e-like decimal.
 */
#ifndef FIRMWARE_TEXT_OUTPUT_H
#define FIRMWARE_TEXT_OUTPUT_H

#include <stdint.h>

void text_word(const char *word);
void text_uint(uint32_t value);
void text_int(int32_t value);
void text_hex(uint32_t value);       /* 0x and 8 hex digits */
void text_float_bits(float value);   /* 8 hex digits of the bits, no 0x */
void text_float_decimal(float value); /* about 6 significant digits, for display only */
void text_line_end(void);

/* The IEEE-754 bits of a float. */
uint32_t float_bits(float value);

#endif /* FIRMWARE_TEXT_OUTPUT_H */
