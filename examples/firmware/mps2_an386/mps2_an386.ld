/*
 * Linker script for QEMU's mps2-an386 (Arm MPS2 with the AN386 FPGA image: Cortex-M4 with
 * FPU). QEMU's memory map of that board (hw/arm/mps2.c, docs/system/arm/mps2.rst):
 *   0x00000000 .. 0x003fffff  ZBT SSRAM1, 4 MiB: code and constants ("flash"; QEMU loads
 *                             the ELF here and the core boots from the vector table at 0)
 *   0x20000000 .. 0x203fffff  ZBT SSRAM2/3, 4 MiB: data, bss and the stack
 * Both are RAM in QEMU; on the real board SSRAM1 is loaded by the MCC before reset.
 */
ENTRY(Reset_Handler)

STACK_SIZE = 16K;

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .vectors :
    {
        KEEP(*(.vectors))
    } > FLASH

    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        KEEP(*(.init))
        KEEP(*(.fini))
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    /* Initialized data: stored after the code, copied to RAM by the reset handler. */
    .data : ALIGN(4)
    {
        __data_start__ = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end__ = .;
    } > RAM AT > FLASH
    __data_load__ = LOADADDR(.data);

    .bss (NOLOAD) : ALIGN(4)
    {
        __bss_start__ = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end__ = .;
    } > RAM

    /* The stack: STACK_SIZE bytes at the top of RAM, growing down from __stack_top__. */
    .stack (NOLOAD) : ALIGN(8)
    {
        __stack_limit__ = ORIGIN(RAM) + LENGTH(RAM) - STACK_SIZE;
    } > RAM
    __stack_top__ = ORIGIN(RAM) + LENGTH(RAM);
    ASSERT(__bss_end__ <= __stack_limit__, "data and bss overlap the stack")
}
