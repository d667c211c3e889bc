// libFuzzer harness: io::parse_scene_json (float or double scenes, see use_float).
// SPDX-License-Identifier: MIT
#include <envmotion/io/scene_json.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const auto text = envmotion_fuzz::as_text(data, size);
    envmotion_fuzz::guarded([&] {
        if (envmotion_fuzz::use_float(size)) {
            const auto scene = envmotion::io::parse_scene_json<float>(text, "fuzz.json");
            envmotion_fuzz::keep(scene.size());
        } else {
            const auto scene = envmotion::io::parse_scene_json<double>(text, "fuzz.json");
            envmotion_fuzz::keep(scene.size());
        }
    });
    return 0;
}
