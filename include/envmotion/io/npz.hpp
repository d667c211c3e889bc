// Reads uncompressed NumPy .npz archives (numpy.savez: a ZIP of stored .npy members).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_IO_NPZ_HPP
#define ENVMOTION_IO_NPZ_HPP

#include <envmotion/error.hpp>
#include <envmotion/io/detail/weights_bytes.hpp>
#include <envmotion/io/detail/weights_tensors.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <span>
#include <string>

namespace envmotion::io {

namespace detail {

/// One .npy member: magic "\x93NUMPY", version 1.x (u16 header length) or 2.x/3.x (u32), a
/// Python dict literal with 'descr' ('<f4' or '<f8'), 'fortran_order' (False) and 'shape'.
inline Tensor parse_npy(const unsigned char* data, std::size_t size, const std::string& where) {
    ByteReader r(data, size, where);
    const std::string magic = r.str(6, "npy magic");
    if (magic != "\x93NUMPY") ENVMOTION_THROW(parse_error, where + ": not a .npy member (bad magic)");
    const unsigned char major = *r.take(1, "npy version");
    r.take(1, "npy version");
    const std::size_t hlen = major == 1 ? r.u16("npy header length") : r.u32("npy header length");
    const std::string h = r.str(hlen, "npy header");
    auto value_of = [&](const std::string& key) -> std::string {
        const auto k = h.find("'" + key + "'");
        if (k == std::string::npos) ENVMOTION_THROW(parse_error, where + ": npy header lacks '" + key + "': " + h);
        const auto colon = h.find(':', k);
        const std::size_t b = colon == std::string::npos ? std::string::npos : h.find_first_not_of(' ', colon + 1);
        // (The header is untrusted: a key at its very end used to index past the string.)
        if (b == std::string::npos)
            ENVMOTION_THROW(parse_error, where + ": npy header: expected a value after '" + key + "': " + h);
        std::size_t e;
        if (h[b] == '\'' || h[b] == '(') {
            e = h.find(h[b] == '(' ? ')' : '\'', b + 1);
            if (e == std::string::npos)
                ENVMOTION_THROW(parse_error, where + ": npy header: unterminated value of '" + key + "': " + h);
            ++e;
        } else {
            e = std::min(h.find_first_of(",}", b), h.size());
        }
        return h.substr(b, e - b);
    };
    const std::string descr = value_of("descr");
    if (descr != "'<f4'" && descr != "'<f8'")
        ENVMOTION_THROW(parse_error, where + ": dtype " + descr + " is not supported (expected '<f4' or '<f8')");
    if (value_of("fortran_order") != "False")
        ENVMOTION_THROW(parse_error, where + ": fortran_order arrays are not supported (save C-contiguous arrays)");
    Tensor t;
    const std::string shape = value_of("shape");  // "(a, b)" or "(a,)" or "()"
    std::size_t count = 1, pos = 1;
    while (pos < shape.size()) {
        const std::size_t e = shape.find_first_of(",)", pos);
        const std::string num = shape.substr(pos, e - pos);
        if (num.find_first_not_of(' ') != std::string::npos) {
            char* end = nullptr;
            errno = 0;
            const unsigned long long v = std::strtoull(num.c_str(), &end, 10);
            const bool digits_only = num.find_first_not_of(" 0123456789") == std::string::npos;
            const std::size_t limit = r.remaining() / (descr == "'<f4'" ? 4 : 8);
            // Checked: shape (2^32, 2^32) wrapped the element count to 0 and was accepted.
            if (!digits_only || errno == ERANGE || end == num.c_str() || (v != 0 && count > limit / v))
                ENVMOTION_THROW(parse_error, where + ": npy shape " + shape + ": expected non-negative integers whose product fits the " +
                                                 std::to_string(r.remaining()) + " data bytes");
            t.shape.push_back(static_cast<std::size_t>(v));
            count *= t.shape.back();
        }
        if (e == std::string::npos || shape[e] == ')') break;
        pos = e + 1;
    }
    const std::size_t elem = descr == "'<f4'" ? 4 : 8;
    const unsigned char* p = r.take(r.checked_size(count, elem, "npy data") * elem, "npy data");
    t.data.resize(count);
    for (std::size_t i = 0; i < count; ++i) {
        if (elem == 4) {
            std::uint32_t u = static_cast<std::uint32_t>(p[4 * i]) | (static_cast<std::uint32_t>(p[4 * i + 1]) << 8) |
                              (static_cast<std::uint32_t>(p[4 * i + 2]) << 16) | (static_cast<std::uint32_t>(p[4 * i + 3]) << 24);
            std::memcpy(&t.data[i], &u, 4);
        } else {
            std::uint64_t u = 0;
            for (int k = 7; k >= 0; --k) u = (u << 8) | p[8 * i + static_cast<std::size_t>(k)];
            double v;
            std::memcpy(&v, &u, 8);
            t.data[i] = static_cast<float>(v);
        }
    }
    return t;
}

}  // namespace detail

/// Parses an .npz held in memory: ZIP local file entries, each a stored (uncompressed) .npy;
/// member names lose their ".npy" suffix. Compressed archives (numpy.savez_compressed), data
/// descriptors and encryption are refused with a clear message; member CRC-32s are checked.
inline TensorMap parse_npz(std::span<const unsigned char> bytes, const std::string& file) {
    detail::ByteReader r(bytes.data(), bytes.size(), file);
    TensorMap out;
    while (r.remaining() >= 4) {
        const std::size_t at = r.offset();
        const std::uint32_t sig = r.u32("zip signature");
        if (sig == 0x02014b50u || sig == 0x06054b50u || sig == 0x06064b50u) break;  // central directory: done
        if (sig != 0x04034b50u)
            ENVMOTION_THROW(parse_error, file + ": offset " + std::to_string(at) + ": expected a ZIP local file header (PK\\3\\4), found " + detail::hex32(sig));
        r.u16("zip version");
        const std::uint16_t flags = r.u16("zip flags");
        const std::uint16_t method = r.u16("zip method");
        r.u32("zip time");
        const std::uint32_t crc = r.u32("zip crc");
        std::uint64_t csize = r.u32("zip compressed size");
        std::uint64_t usize = r.u32("zip size");
        const std::uint16_t nlen = r.u16("zip name length");
        const std::uint16_t xlen = r.u16("zip extra length");
        std::string name = r.str(nlen, "zip member name");
        const std::size_t extra_at = r.offset();
        const unsigned char* extra = r.take(xlen, "zip extra field");
        if (flags & 0x1u) ENVMOTION_THROW(parse_error, file + ": member '" + name + "' is encrypted");
        if (flags & 0x8u)
            ENVMOTION_THROW(parse_error, file + ": member '" + name + "' uses a data descriptor (streamed ZIP); rewrite it with numpy.savez");
        if (method != 0)
            ENVMOTION_THROW(parse_error, file + ": member '" + name + "' is compressed (method " + std::to_string(method) +
                                             "); only uncompressed .npz (numpy.savez, not savez_compressed) is supported");
        if (csize == 0xFFFFFFFFu || usize == 0xFFFFFFFFu) {  // ZIP64: sizes in extra field 0x0001
            detail::ByteReader x(extra, xlen, file + " (zip64 extra at offset " + std::to_string(extra_at) + ")");
            bool found = false;
            while (x.remaining() >= 4) {
                const std::uint16_t id = x.u16("extra id"), len = x.u16("extra length");
                if (id == 0x0001) {
                    if (usize == 0xFFFFFFFFu) usize = x.u64("zip64 size");
                    if (csize == 0xFFFFFFFFu) csize = x.u64("zip64 compressed size");
                    found = true;
                    break;
                }
                x.take(len, "extra field");
            }
            if (!found) ENVMOTION_THROW(parse_error, file + ": member '" + name + "': ZIP64 sizes missing");
        }
        if (csize != usize)
            ENVMOTION_THROW(parse_error, file + ": member '" + name + "': stored size " + std::to_string(csize) +
                                             " differs from its size " + std::to_string(usize));
        const std::size_t data_at = r.offset();
        const unsigned char* data = r.take(r.checked_size(usize, 1, "member '" + name + "' data"), "member '" + name + "' data");
        const std::uint32_t actual = detail::crc32(data, static_cast<std::size_t>(usize));
        if (actual != crc)
            ENVMOTION_THROW(parse_error, file + ": member '" + name + "' at offset " + std::to_string(data_at) +
                                             ": CRC-32 " + detail::hex32(actual) + " does not match the stored " + detail::hex32(crc));
        if (name.size() > 4 && name.compare(name.size() - 4, 4, ".npy") == 0) name.resize(name.size() - 4);
        out.emplace(name, detail::parse_npy(data, static_cast<std::size_t>(usize), file + ": member '" + name + ".npy'"));
    }
    if (out.empty()) ENVMOTION_THROW(parse_error, file + ": no .npy members found (not an .npz archive?)");
    return out;
}

inline TensorMap read_npz(const std::filesystem::path& path) {
    const auto bytes = detail::read_file_bytes(path);
    return parse_npz(bytes, path.string());
}

/// LSTM + Dense parameters from an .npz with PyTorch state_dict names (see params_from_tensors).
inline nn::LstmDenseParams read_npz_params(const std::filesystem::path& path) {
    return params_from_tensors(read_npz(path), path.string());
}

}  // namespace envmotion::io

#endif
