// A consumer of an installed envmotion: the include directory comes from find_package alone.
// SPDX-License-Identifier: MIT
#include <envmotion/version.hpp>

#include <cstdio>
#include <cstring>

int main() {
    if (std::strchr(envmotion::version::string, '.') == nullptr) {
        std::puts("consumer_cxx: bad version string");
        return 1;
    }
    std::printf("consumer_cxx OK, envmotion %s from the installed headers\n", envmotion::version::string);
    return 0;
}
