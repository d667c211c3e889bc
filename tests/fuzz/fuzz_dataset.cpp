// libFuzzer harness: dataset::parse_dataset (.emds image) and the report over what it returns.
// SPDX-License-Identifier: MIT
#include <envmotion/dataset/dataset.hpp>

#include "fuzz_common.hpp"

ENVMOTION_FUZZ_TEST_ONE_INPUT(dataset) {
    const auto bytes = envmotion_fuzz::as_text(data, size);
    envmotion_fuzz::guarded([&] {
        const auto ds = envmotion::dataset::parse_dataset(bytes, "fuzz.emds");
        envmotion_fuzz::keep(ds.frames());
        const auto report = envmotion::dataset::dataset_report(ds);
        envmotion_fuzz::keep(report.size());
    });
    return 0;
}
