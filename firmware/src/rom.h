/* Constant tables in flash on the AVR (PROGMEM: no RAM copy), plain const on the host. */
#ifndef SNP_ROM_H
#define SNP_ROM_H

#ifdef __AVR__
#include <avr/pgmspace.h>
#define ROM PROGMEM
#define rom_read_byte(p) pgm_read_byte(p)
#define rom_read_ptr(p) pgm_read_ptr(p)
#define rom_read_word(p) pgm_read_word(p)
#else
#define ROM
#define rom_read_byte(p) (*(const uint8_t *)(p))
#define rom_read_ptr(p) (*(void *const *)(p))
#define rom_read_word(p) (*(const uint16_t *)(p))
#endif

#endif /* SNP_ROM_H */
