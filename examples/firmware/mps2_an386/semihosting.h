/*
 * semihosting.h: the few Arm semihosting calls the firmware uses (console output and exit
 * status), for a debugger or QEMU (-semihosting-config enable=on,target=native).
 *
 * On M-profile cores a semihosting call is `bkpt 0xAB` with the operation number in r0 and
 * its parameter in r1 (Arm "Semihosting for AArch32 and AArch64", v2.0). Without a host
 * attached, bkpt is a fault: this firmware only runs under QEMU or a debugger.
 */
#ifndef FIRMWARE_SEMIHOSTING_H
#define FIRMWARE_SEMIHOSTING_H

/* SYS_WRITE0: writes a NUL-terminated string to the host's console. */
void semihosting_write0(const char *text);

/* SYS_EXIT_EXTENDED with ADP_Stopped_ApplicationExit: QEMU exits with `status`. */
void semihosting_exit(int status) __attribute__((noreturn));

#endif /* FIRMWARE_SEMIHOSTING_H */
