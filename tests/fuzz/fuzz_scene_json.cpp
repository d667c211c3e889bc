// libFuzzer harness: io::parse_scene_json (float or double scenes, see use_float).
// SPDX-License-Identifier: MIT
#include <envmotion/io/scene_json.hpp>

#include "fuzz_common.hpp"

ENVMOTION_FUZZ_TEST_ONE_INPUT(scene_json) {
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
