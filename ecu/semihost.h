/* semihost.h -- the two ARM semihosting calls the harness uses (output, exit). Harness only:
 * the library never prints. */
#ifndef ECU_SEMIHOST_H
#define ECU_SEMIHOST_H

/* SYS_WRITE0: write a NUL-terminated string to the host console. */
void sh_write0(const char *s);

/* SYS_EXIT: stop the target; code 0 -> QEMU exits 0, anything else -> QEMU exits 1. */
void sh_exit(int code);

#endif /* ECU_SEMIHOST_H */
