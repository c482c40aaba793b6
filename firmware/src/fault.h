/* Fault bookkeeping: the current mask, which faults are latched (need clear_fault), whether
 * each cause is still present, and a small queue of fault events waiting to be sent.
 * Any latched fault means the safe state: vibrator off, motion halted holding position,
 * motion and vibrate commands refused with FAULTED (app.c enforces it). */
#ifndef SNP_FAULT_H
#define SNP_FAULT_H

#include <stdint.h>

#include "snp_messages.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FAULT_QUEUE 4u /* a power of 2 */

/* Packed: the fault message's fields around the mask, as the wire has them (events.c). */
struct __attribute__((packed)) fault_event {
    uint8_t code;
    uint8_t latched;
    uint16_t faults; /* the mask, written when the event is sent */
    int32_t detail;
    uint32_t t_us;
};

struct faults {
    uint16_t active;  /* bits shown to the host: latched ones and present non-latching ones */
    uint16_t latched; /* stays set until clear_fault */
    uint16_t present; /* the cause is still there (clear_fault refuses these) */
    uint8_t head, tail, count; /* head, tail: byte offsets into q (no index multiplies) */
    struct fault_event q[FAULT_QUEUE];
};

void fault_init(struct faults *f);
/* The cause of `code` appeared. Latches if the spec marks the code latching and `latch` is set.
 * Queues an event only on entry (bit not already active), so a persisting cause cannot flood. */
void fault_raise(struct faults *f, uint8_t code, uint8_t latch, int32_t detail, uint32_t now_us);
/* The causes in mask went away: non-latching bits clear, latched ones wait for clear_fault. */
void fault_resolve_mask(struct faults *f, uint16_t mask);
/* Inline so that a constant code is a constant mask (no run-time shift at each call site). */
static inline void fault_resolve(struct faults *f, uint8_t code) { fault_resolve_mask(f, SNP_FAULT_BIT(code)); }
/* clear_fault(mask): SNP_ERR_FAULTED (nothing cleared) if a cause in mask persists. */
uint8_t fault_clear(struct faults *f, uint16_t mask);
uint8_t fault_safe_state(const struct faults *f);
/* Oldest queued event, 0 when none; fault_pop removes it once sent (only after a peek that
 * returned one: it does not test for an empty queue). */
struct fault_event *fault_peek(struct faults *f);
void fault_pop(struct faults *f);

#ifdef __cplusplus
}
#endif

#endif /* SNP_FAULT_H */
