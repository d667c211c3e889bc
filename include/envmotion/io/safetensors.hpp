// Reads .safetensors files (Hugging Face's format: u64 header length, JSON header, raw tensors).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_IO_SAFETENSORS_HPP
#define ENVMOTION_IO_SAFETENSORS_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/detail/weights_bytes.hpp>
#include <envmotion/io/detail/weights_tensors.hpp>
#include <envmotion/nn/weight_storage.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <span>
#include <string>

namespace envmotion::io {

/// Parses safetensors bytes: little-endian u64 N, an N-byte JSON object mapping names to
/// {"dtype", "shape", "data_offsets": [begin, end]} (offsets relative to the end of the header),
/// optional "__metadata__" (ignored). dtypes F32, F64 and BF16 are converted to float; others
/// fail. Every error names the file, the tensor and what was expected / found.
inline TensorMap parse_safetensors(std::span<const unsigned char> bytes, const std::string& file) {
    detail::ByteReader r(bytes.data(), bytes.size(), file);
    const std::uint64_t n = r.u64("header length");
    const std::size_t hlen = r.checked_size(n, 1, "JSON header");
    const std::string text = r.str(hlen, "JSON header");
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object())
        ENVMOTION_THROW(parse_error, file + ": safetensors header at offset 8 is not a JSON object");
    const std::size_t base = 8 + hlen;
    const std::size_t data_size = bytes.size() - base;
    TensorMap out;
    for (auto it = j.begin(); it != j.end(); ++it) {
        if (it.key() == "__metadata__") continue;
        const std::string& name = it.key();
        const auto& d = it.value();
        if (!d.is_object() || !d.contains("dtype") || !d.contains("shape") || !d.contains("data_offsets") ||
            !d["dtype"].is_string() || !d["shape"].is_array() || !d["data_offsets"].is_array() || d["data_offsets"].size() != 2)
            ENVMOTION_THROW(parse_error, file + ": tensor '" + name + "': expected {dtype, shape, data_offsets[2]}, found " + d.dump());
        const std::string dtype = d["dtype"].get<std::string>();
        std::size_t elem = 0;
        if (dtype == "F32") elem = 4;
        else if (dtype == "F64") elem = 8;
        else if (dtype == "BF16") elem = 2;
        else ENVMOTION_THROW(parse_error, file + ": tensor '" + name + "': dtype " + dtype + " is not supported (F32, F64, BF16)");
        Tensor t;
        std::size_t count = 1;
        for (const auto& s : d["shape"]) {
            if (!s.is_number_unsigned()) ENVMOTION_THROW(parse_error, file + ": tensor '" + name + "': shape must hold non-negative integers");
            t.shape.push_back(s.get<std::size_t>());
            // Checked: a wrapped product (shape [2^62 + 1] x F32 "needs" 4 bytes) sized the
            // tensor from the unwrapped count.
            if (t.shape.back() != 0 && count > (data_size / elem) / t.shape.back())
                ENVMOTION_THROW(parse_error, file + ": tensor '" + name + "': shape " + d["shape"].dump() + " of " + dtype +
                                                 " needs more than the " + std::to_string(data_size) + " data bytes of the file");
            count *= t.shape.back();
        }
        const auto& off = d["data_offsets"];
        if (!off[0].is_number_unsigned() || !off[1].is_number_unsigned())
            ENVMOTION_THROW(parse_error, file + ": tensor '" + name + "': data_offsets must be non-negative integers");
        const std::size_t b = off[0].get<std::size_t>(), e = off[1].get<std::size_t>();
        if (b > e || e > data_size)
            ENVMOTION_THROW(parse_error, file + ": tensor '" + name + "': data_offsets [" + std::to_string(b) + ", " +
                                             std::to_string(e) + "] outside the " + std::to_string(data_size) +
                                             " data bytes (file truncated?)");
        if (e - b != count * elem)
            ENVMOTION_THROW(dimension_error, file + ": tensor '" + name + "': " + std::to_string(e - b) + " bytes but shape and " +
                                                 dtype + " need " + std::to_string(count * elem));
        const unsigned char* p = bytes.data() + base + b;
        t.data.resize(count);
        for (std::size_t i = 0; i < count; ++i) {
            if (elem == 4) {
                std::uint32_t u = static_cast<std::uint32_t>(p[4 * i]) | (static_cast<std::uint32_t>(p[4 * i + 1]) << 8) |
                                  (static_cast<std::uint32_t>(p[4 * i + 2]) << 16) | (static_cast<std::uint32_t>(p[4 * i + 3]) << 24);
                std::memcpy(&t.data[i], &u, 4);
            } else if (elem == 8) {
                std::uint64_t u = 0;
                for (int k = 7; k >= 0; --k) u = (u << 8) | p[8 * i + static_cast<std::size_t>(k)];
                double v;
                std::memcpy(&v, &u, 8);
                t.data[i] = static_cast<float>(v);
            } else {
                t.data[i] = nn::to_float(nn::bf16{static_cast<std::uint16_t>(p[2 * i] | (p[2 * i + 1] << 8))});
            }
        }
        out.emplace(name, std::move(t));
    }
    return out;
}

inline TensorMap read_safetensors(const std::filesystem::path& path) {
    const auto bytes = detail::read_file_bytes(path);
    return parse_safetensors(bytes, path.string());
}

/// LSTM + Dense parameters from a safetensors file with PyTorch state_dict names
/// (see params_from_tensors).
inline nn::LstmDenseParams read_safetensors_params(const std::filesystem::path& path) {
    return params_from_tensors(read_safetensors(path), path.string());
}

}  // namespace envmotion::io

#endif
