/* startup.h -- what the reset code (startup.c) offers the harness. */
#ifndef ECU_STARTUP_H
#define ECU_STARTUP_H

#include <stdint.h>

/* Bytes of the stack reserved by the linker script (ECU_STACK_SIZE in ecu.ld). */
uint32_t ecu_stack_size(void);

/* Peak stack use so far in bytes: the stack is painted at reset, this finds the deepest
 * overwritten word (a lower bound on the true peak: a frame that writes the paint value
 * itself would not count, which the harness never relies on). */
uint32_t ecu_stack_peak(void);

/* Paint the unused stack again (below the caller's frame): the next ecu_stack_peak is the
 * peak since this call (the harness measures each replayed call on its own). */
void ecu_stack_paint(void);

#endif /* ECU_STARTUP_H */
