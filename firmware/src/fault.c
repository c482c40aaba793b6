/* Fault latching and the fault event queue. */
#include "fault.h"

#include "opaque.h"

void fault_init(struct faults *f)
{
    f->active = 0;
    f->latched = 0;
    f->present = 0;
    f->head = 0;
    f->tail = 0;
    f->count = 0;
}

/* The ring's next byte offset. noinline (measured): three callers, -18 B */
__attribute__((noinline)) static uint8_t next_slot(uint8_t at)
{
    at = (uint8_t)(at + sizeof(struct fault_event));
    return at == sizeof(((struct faults *)0)->q) ? 0u : at;
}

static struct fault_event *slot(struct faults *f, uint8_t at) { return (struct fault_event *)((uint8_t *)f->q + at); }

void fault_raise(struct faults *f, uint8_t code, uint8_t latch, int32_t detail, uint32_t now_us)
{
    f = OPAQUE(f); /* field access by displacement: see opaque.h */
    uint16_t bit = SNP_FAULT_BIT(code);
    uint8_t latching = latch && (SNP_FAULT_LATCHING_MASK & bit) != 0u;
    f->present |= bit;
    if (f->active & bit) {
        return;
    }
    f->active |= bit;
    if (latching) {
        f->latched |= bit;
    }
    if (f->count == FAULT_QUEUE) { /* full: the oldest detail is dropped, its bit is still in the mask */
        f->head = next_slot(f->head);
        f->count--;
    }
    struct fault_event *e = slot(f, f->tail);
    f->tail = next_slot(f->tail);
    e->code = code;
    e->latched = latching;
    e->detail = detail;
    e->t_us = now_us;
    f->count++;
}

void fault_resolve_mask(struct faults *f, uint16_t mask)
{
    f = OPAQUE(f); /* field access by displacement: see opaque.h (measured) */
    f->present &= (uint16_t)~mask;
    f->active &= (uint16_t)~(mask & (uint16_t)~f->latched);
}

uint8_t fault_clear(struct faults *f, uint16_t mask)
{
    f = OPAQUE(f); /* field access by displacement: see opaque.h (measured) */
    if (f->present & f->latched & mask) {
        return SNP_ERR_FAULTED;
    }
    uint16_t clear = mask & f->latched;
    f->latched &= (uint16_t)~clear;
    f->active &= (uint16_t)~(clear & (uint16_t)~f->present);
    return SNP_ERR_OK;
}

uint8_t fault_safe_state(const struct faults *f) { return f->latched != 0u; }

struct fault_event *fault_peek(struct faults *f)
{
    return f->count ? slot(f, f->head) : 0;
}

void fault_pop(struct faults *f)
{
    f->head = next_slot(f->head);
    f->count--;
}
