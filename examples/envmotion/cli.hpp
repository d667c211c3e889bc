// Small command-line framework for bin/envmotion: a registry of subcommands and an argument reader.
// SPDX-License-Identifier: MIT
#pragma once

#include <envmotion/error.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace envmotion_cli {

/// Thrown for bad command-line use; main prints the message plus the subcommand's usage, exit 2.
struct usage_error : std::runtime_error {
    using std::runtime_error::runtime_error;
};

/// The arguments after the subcommand words. Options look like `--name value` or `--name=value`;
/// flags are `--name`. Every option a command reads is remembered, so unknown ones are reported.
class Args {
public:
    Args(std::vector<std::string> words, std::set<std::string> flag_names)
        : flag_names_(std::move(flag_names)) {
        for (std::size_t i = 0; i < words.size(); ++i) {
            const std::string& w = words[i];
            if (w.size() > 2 && w.rfind("--", 0) == 0) {
                auto eq = w.find('=');
                std::string name = w.substr(2, eq == std::string::npos ? std::string::npos : eq - 2);
                if (eq != std::string::npos) {
                    options_[name].push_back(w.substr(eq + 1));
                } else if (flag_names_.count(name)) {
                    options_[name].push_back("");
                } else if (i + 1 < words.size()) {
                    options_[name].push_back(words[++i]);
                } else {
                    throw usage_error("option --" + name + " needs a value");
                }
            } else {
                positional_.push_back(w);
            }
        }
    }

    /// Positional argument i (0-based), or a usage error naming it.
    const std::string& positional(std::size_t i, const char* what) {
        used_positional_ = std::max(used_positional_, i + 1);
        if (i >= positional_.size()) throw usage_error(std::string("missing argument ") + what);
        return positional_[i];
    }
    std::optional<std::string> option(const std::string& name) {
        known_.insert(name);
        auto it = options_.find(name);
        if (it == options_.end()) return std::nullopt;
        return it->second.back();
    }
    std::vector<std::string> options(const std::string& name) {
        known_.insert(name);
        auto it = options_.find(name);
        return it == options_.end() ? std::vector<std::string>{} : it->second;
    }
    std::string required(const std::string& name) {
        auto v = option(name);
        if (!v) throw usage_error("missing required option --" + name);
        return *v;
    }
    bool flag(const std::string& name) {
        known_.insert(name);
        return options_.count(name) != 0;
    }
    /// A number option; a usage error names the option and the text when it is not a number.
    double number(const std::string& name, double fallback) {
        auto v = option(name);
        return v ? to_number(*v, "--" + name) : fallback;
    }
    /// A number option that must be finite and > 0 (scales, frame rates); usage error otherwise.
    double positive(const std::string& name, double fallback) {
        const double v = number(name, fallback);
        if (!(v > 0.0) || !std::isfinite(v))
            throw usage_error("--" + name + ": expected a positive number, found " + std::to_string(v));
        return v;
    }
    static double to_number(const std::string& text, const std::string& what) {
        char* end = nullptr;
        double d = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size())
            throw usage_error(what + ": expected a number, found '" + text + "'");
        return d;
    }
    /// A settings field's value text: true / false as booleans, anything else as a number (a
    /// usage error naming `what` when it is not one); the field's own check says what fits.
    static nlohmann::json to_field_value(const std::string& text, const std::string& what) {
        if (text == "true" || text == "false") return text == "true";
        return to_number(text, what);
    }
    /// "F=V,F=V" -> fn(field, value) per pair, in order; an item without a field name and '=' is a
    /// usage error naming `flag` and the known `fields`.
    template <class Fn>
    static void for_each_field_pair(const std::string& text, const std::string& flag, const std::string& fields, Fn fn) {
        std::stringstream ss(text);
        for (std::string item; std::getline(ss, item, ',');) {
            const auto eq = item.find('=');
            if (eq == std::string::npos || eq == 0)
                throw usage_error(flag + ": expected FIELD=VALUE pairs separated by commas (fields " + fields + "), found '" + item + "'");
            fn(item.substr(0, eq), item.substr(eq + 1));
        }
    }
    /// `text` as numbers separated by `sep` ("0.85,1.2"); usage error naming `what` when a part is
    /// not a number or not finite.
    static std::vector<double> to_numbers(const std::string& text, const std::string& what, char sep = ',') {
        std::vector<double> v;
        std::size_t b = 0;
        while (true) {
            const std::size_t e = text.find(sep, b);
            v.push_back(to_number(text.substr(b, e == std::string::npos ? std::string::npos : e - b), what));
            if (e == std::string::npos) break;
            b = e + 1;
        }
        for (double d : v)
            if (!std::isfinite(d)) throw usage_error(what + ": expected finite numbers, found '" + text + "'");
        return v;
    }
    /// Fails on options nobody asked for and on extra positional arguments.
    void finish() const {
        for (const auto& [name, values] : options_)
            if (!known_.count(name)) throw usage_error("unknown option --" + name);
        if (positional_.size() > used_positional_)
            throw usage_error("unexpected argument '" + positional_[used_positional_] + "'");
    }

private:
    std::set<std::string> flag_names_;
    std::map<std::string, std::vector<std::string>> options_;
    std::vector<std::string> positional_;
    std::set<std::string> known_;
    std::size_t used_positional_ = 0;
};

struct Command {
    std::string path;      ///< e.g. "bvh info"
    std::string summary;   ///< one line for the command list
    std::string usage;     ///< full --help text
    std::set<std::string> flags;  ///< option names that take no value
    std::function<int(Args&)> run;
};

inline std::vector<Command>& registry() {
    static std::vector<Command> commands;
    return commands;
}

/// Registers a subcommand at static-initialisation time: `static Register r{...};` in cmd_*.cpp.
struct Register {
    explicit Register(Command c) { registry().push_back(std::move(c)); }
};

/// ENVMOTION_DATA_DIR from the environment, else the configured default.
inline std::string data_dir() {
    if (const char* env = std::getenv("ENVMOTION_DATA_DIR"); env && *env) return env;
#ifdef ENVMOTION_DEFAULT_DATA_DIR
    return ENVMOTION_DEFAULT_DATA_DIR;
#else
    return "../shared/data";
#endif
}

}  // namespace envmotion_cli
