// Drives one library error path on bad input (argv[1] names it). Built twice: with exceptions it
// prints the error's what() and exits 0; under -fno-exceptions ENVMOTION_THROW must print the same
// text to stderr and abort, so reaching the end of main there is a failure (run_error_path.cmake).
// SPDX-License-Identifier: MIT
#include <envmotion/error.hpp>
#include <envmotion/io/bvh.hpp>
#include <envmotion/io/scene_json.hpp>
#include <envmotion/io/weights.hpp>

#include <cstdio>
#include <span>
#include <string>
#include <vector>

namespace {

// Each case calls a public parser on malformed input; every one of them must raise an error.
void run_case(const std::string& name) {
    using namespace envmotion;
    if (name == "bvh") {
        // A hierarchy cut off inside the root joint.
        static_cast<void>(io::parse_bvh<double>("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n", "cut.bvh"));
    } else if (name == "scene_json") {
        // nlohmann's parser runs with allow_exceptions=false; the library reports the syntax error.
        static_cast<void>(io::parse_scene_json<float>("{\"boxes\": [ {\"name\": \"a\",", "cut.json"));
    } else if (name == "model") {
        // Twelve bytes: the magic and part of the version, nothing else.
        const std::vector<unsigned char> bytes = {'E', 'M', 'W', 'M', 'O', 'D', 'E', 'L', 1, 0, 0, 0};
        static_cast<void>(io::parse_model_file(std::span<const unsigned char>(bytes), "short.emw"));
    } else {
        std::fprintf(stderr, "error_paths: unknown case '%s' (expected bvh, scene_json or model)\n", name.c_str());
        std::exit(2);
    }
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: error_paths bvh|scene_json|model\n");
        return 2;
    }
#if ENVMOTION_HAS_EXCEPTIONS
    try {
        run_case(argv[1]);
    } catch (const envmotion::error& e) {
        std::printf("%s\n", e.what());
        return 0;
    }
    std::fprintf(stderr, "error_paths: case '%s' raised no error\n", argv[1]);
    return 1;
#else
    run_case(argv[1]);
    std::fprintf(stderr, "error_paths: case '%s' returned under -fno-exceptions instead of aborting\n", argv[1]);
    return 0;
#endif
}
