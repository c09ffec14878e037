/* ecu.ld -- linker script of the ECU firmware for QEMU mps2-an386 (Cortex-M4F, AN386 memory map:
 * ZBT SSRAM1 4 MiB at 0x00000000 (code, the vector table at 0), ZBT SSRAM2&3 4 MiB at 0x20000000).
 *
 * FLASH and RAM are declared with the ECU budget (1 MiB, 64 KiB), not the board's size, so an
 * image that does not fit fails to link. The replay vectors (.replay, test data only) go to
 * REPLAY, the rest of SSRAM1, outside the budget. */
MEMORY
{
    FLASH  (rx)  : ORIGIN = 0x00000000, LENGTH = 1M
    REPLAY (r)   : ORIGIN = 0x00100000, LENGTH = 3M
    RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 64K
}

ECU_STACK_SIZE = DEFINED(ECU_STACK_SIZE) ? ECU_STACK_SIZE : 8K;

ENTRY(Reset_Handler)

SECTIONS
{
    .isr_vector :
    {
        KEEP(*(.isr_vector))
    } > FLASH

    .text :
    {
        *(.text .text.*)
        *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
    } > FLASH

    .rodata :
    {
        *(.rodata .rodata.*)
        . = ALIGN(8);
    } > FLASH

    .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
    .ARM.exidx :
    {
        __exidx_start = .;
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
        __exidx_end = .;
    } > FLASH

    .replay :
    {
        KEEP(*(.replay .replay.*))
    } > REPLAY

    .data : ALIGN(8)
    {
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(8);
        _edata = .;
    } > RAM AT > FLASH
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(8)
    {
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(8);
        _ebss = .;
    } > RAM

    .stack (NOLOAD) : ALIGN(8)
    {
        _sstack = .;
        . = . + ECU_STACK_SIZE;
        . = ALIGN(8);
        _estack = .;
    } > RAM

    /DISCARD/ : { *(.init .fini .init_array* .fini_array* .preinit_array*) }
}
