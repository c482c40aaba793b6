/* OPAQUE(p): the same pointer, but the optimiser no longer knows where it points.
 *
 * Why: every driver's state lives in the one static struct app, so after inlining and
 * constant propagation GCC addresses each field absolutely (lds/sts: 4 bytes of flash per byte
 * moved, 16 per uint32_t). Through a pointer register the same access is ldd/std with a
 * displacement (2 bytes), and the driver structs are small enough (< 64 bytes to most fields)
 * for that. Used only where it measured smaller (`grep -n OPAQUE firmware/src`; session 3 swept
 * every use and every struct-pointer function entry on clean builds, keeping it only where the
 * image shrank); elsewhere it was no gain or a loss, so it is not sprinkled everywhere.
 * It costs nothing at run time (an empty asm) and changes no behaviour. */
#ifndef SNP_OPAQUE_H
#define SNP_OPAQUE_H

#define OPAQUE(p) ({ __typeof__(p) opaque_p_ = (p); __asm__("" : "+r"(opaque_p_)); opaque_p_; })

#endif /* SNP_OPAQUE_H */
