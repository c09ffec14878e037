/* Standalone driver for the fuzz harnesses (test code, C99): runs LLVMFuzzerTestOneInput on each
 * file named on the command line, without libFuzzer or sanitizers, so a crash input or a whole
 * corpus can be replayed in a debugger, under valgrind, or timed in an optimised build.
 *   replay FILE...   prints one line per file: bytes and seconds. */
#include <stdint.h>
#include <stdio.h>
#include <time.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int main(int argc, char **argv)
{
    static uint8_t buf[1 << 16];
    int i;
    for (i = 1; i < argc; ++i) {
        FILE *f = fopen(argv[i], "rb");
        size_t n;
        clock_t t0;
        if (f == 0) {
            fprintf(stderr, "replay: cannot open %s\n", argv[i]);
            return 2;
        }
        n = fread(buf, 1, sizeof buf, f);
        fclose(f);
        t0 = clock();
        LLVMFuzzerTestOneInput(buf, n);
        printf("%s: %lu bytes, %.3f s\n", argv[i], (unsigned long)n, (double)(clock() - t0) / CLOCKS_PER_SEC);
    }
    return 0;
}
