// The umbrella header in a consumer built with add_subdirectory (its own flags, no -march).
// SPDX-License-Identifier: MIT
#include <envmotion/envmotion.hpp>

int consumer_umbrella_version() { return envmotion::version::major; }
