/* startup.c -- reset and vector table of the ECU firmware (Cortex-M4F, QEMU mps2-an386).
 *
 * At reset: FPU on (CPACR CP10/CP11 full access, needed by the hard-float ABI before any
 * floating-point instruction), .data copied from flash, .bss zeroed, the stack painted
 * (ecu_stack_paint, ecu_stack_peak), then main(); its return value leaves QEMU through semihosting
 * SYS_EXIT. Faults print one line and exit with failure. No C library start-up code. */
#include <stdint.h>

#include "semihost.h"
#include "startup.h"

/* from ecu.ld */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[], _sstack[], _estack[];

int main(void);
void Reset_Handler(void);

#define ECU_CPACR (*(volatile uint32_t *)0xE000ED88UL)
#define ECU_CFSR  (*(volatile uint32_t *)0xE000ED28UL)
#define ECU_HFSR  (*(volatile uint32_t *)0xE000ED2CUL)
#define ECU_STACK_PAINT 0xA5A5A5A5UL

typedef void (*ecu_handler)(void);

/* ARMv7-M vector table: initial SP, then the 15 system exceptions (no interrupt is enabled). */
typedef struct {
    uint32_t *initial_sp;
    ecu_handler exception[15];
} ecu_vector_table;

static void fault_report(const char *name)
{
    static char msg[64];
    static const char hex[] = "0123456789abcdef";
    const char *p = "E fault ";
    uint32_t v[2];
    int n = 0, i, k;
    v[0] = ECU_CFSR;
    v[1] = ECU_HFSR;
    while (*p != '\0') {
        msg[n++] = *p++;
    }
    for (p = name; *p != '\0' && n < 40; ++p) {
        msg[n++] = *p;
    }
    for (k = 0; k < 2; ++k) {               /* " CFSR HFSR" in hex */
        msg[n++] = ' ';
        for (i = 7; i >= 0; --i) {
            msg[n++] = hex[(v[k] >> (4 * i)) & 0xFU];
        }
    }
    msg[n++] = '\n';
    msg[n] = '\0';
    sh_write0(msg);
    sh_exit(1);
}

static void nmi_handler(void) { fault_report("NMI"); }
static void hardfault_handler(void) { fault_report("HardFault"); }
static void memmanage_handler(void) { fault_report("MemManage"); }
static void busfault_handler(void) { fault_report("BusFault"); }
static void usagefault_handler(void) { fault_report("UsageFault"); }
static void unexpected_handler(void) { fault_report("unexpected exception"); }

__attribute__((section(".isr_vector"), used))
const ecu_vector_table ecu_vectors = {
    _estack,
    {
        Reset_Handler,
        nmi_handler,
        hardfault_handler,
        memmanage_handler,
        busfault_handler,
        usagefault_handler,
        0, 0, 0, 0,                 /* reserved */
        unexpected_handler,         /* SVCall */
        unexpected_handler,         /* DebugMonitor */
        0,                          /* reserved */
        unexpected_handler,         /* PendSV */
        unexpected_handler          /* SysTick */
    }
};

/* Everything after the FPU is on; kept out of line so that no floating-point instruction
 * can be scheduled before the CPACR write. */
__attribute__((noinline)) static void ecu_start(void)
{
    volatile uint32_t *dst;
    const volatile uint32_t *src;
    int rc;

    for (src = _sidata, dst = _sdata; dst < _edata; ++src, ++dst) {
        *dst = *src;
    }
    for (dst = _sbss; dst < _ebss; ++dst) {
        *dst = 0;
    }
    ecu_stack_paint();
    rc = main();
    sh_exit(rc);
}

void Reset_Handler(void)
{
    ECU_CPACR |= 0xFUL << 20;                 /* CP10, CP11: full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    ecu_start();
    for (;;) {
        /* sh_exit does not return */
    }
}

__attribute__((noinline)) void ecu_stack_paint(void)
{
    volatile uint32_t *dst;
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    for (dst = _sstack; (uint32_t)dst < sp - 64U; ++dst) {   /* below this frame */
        *dst = ECU_STACK_PAINT;
    }
}

uint32_t ecu_stack_size(void)
{
    return (uint32_t)((uintptr_t)_estack - (uintptr_t)_sstack);
}

uint32_t ecu_stack_peak(void)
{
    const volatile uint32_t *p = _sstack;
    while (p < _estack && *p == ECU_STACK_PAINT) {
        ++p;
    }
    return (uint32_t)((uintptr_t)_estack - (uintptr_t)p);
}
