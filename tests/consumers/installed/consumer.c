/* A C consumer of the installed envmotion::c shared library. SPDX-License-Identifier: MIT */
#include <envmotion/c_api.h>

#include <stdio.h>
#include <string.h>

int main(void) {
    const char* v = em_version();
    const char* level = em_simd_level();
    if (!v || !strchr(v, '.')) {
        puts("consumer_c: bad version");
        return 1;
    }
    if (!level) {
        printf("consumer_c: em_simd_level failed: %s\n", em_last_error());
        return 1;
    }
    printf("consumer_c OK, envmotion %s, SIMD level %s\n", v, level);
    return 0;
}
