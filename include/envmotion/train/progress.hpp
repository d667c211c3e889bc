// train::ProgressDisplay: a live single-line progress display on a terminal, plain lines otherwise.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_PROGRESS_HPP
#define ENVMOTION_TRAIN_PROGRESS_HPP

#include <envmotion/train/reports.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

#if defined(__unix__) || defined(__APPLE__)
#include <unistd.h>
#endif

namespace envmotion::train {

/// True when `f` is an interactive terminal (POSIX isatty; false elsewhere).
inline bool is_terminal(std::FILE* f) noexcept {
#if defined(__unix__) || defined(__APPLE__)
    return f != nullptr && ::isatty(::fileno(f)) == 1;
#else
    static_cast<void>(f);
    return false;
#endif
}

/// "1:02:03" / "2:03" / "7s".
inline std::string format_duration(double seconds) {
    if (!std::isfinite(seconds) || seconds < 0) return "?";
    const auto s = static_cast<long long>(seconds + 0.5);
    char buf[32];
    if (s >= 3600) std::snprintf(buf, sizeof buf, "%lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
    else if (s >= 60) std::snprintf(buf, sizeof buf, "%lld:%02lld", s / 60, s % 60);
    else std::snprintf(buf, sizeof buf, "%llds", s);
    return buf;
}

/// Shows training progress on `out`. Live mode (a terminal): one line rewritten in place at most
/// every `interval` seconds: epoch, step, loss, dev loss, frames/s, ETA; each finished epoch
/// leaves a permanent line. Plain mode (a file or pipe): one line per epoch, plus a step line
/// at most every `plain_interval` seconds, no control characters.
class ProgressDisplay {
public:
    explicit ProgressDisplay(std::FILE* out, bool live, double interval = 0.1, double plain_interval = 30.0)
        : out_(out), live_(live), interval_(interval), plain_interval_(plain_interval) {}
    /// Live exactly when `out` is a terminal.
    explicit ProgressDisplay(std::FILE* out) : ProgressDisplay(out, is_terminal(out)) {}

    bool live() const noexcept { return live_; }

    static std::string step_line(const StepReport& r) {
        char buf[256];
        char dev[32];
        if (std::isfinite(r.dev_loss)) std::snprintf(dev, sizeof dev, "%.5g", r.dev_loss);
        else std::snprintf(dev, sizeof dev, "-");
        std::snprintf(buf, sizeof buf, "epoch %zu/%zu  step %zu/%zu  loss %.5g  dev %s  %.0f frames/s  ETA %s", r.epoch + 1, r.epochs,
                      r.step_in_epoch, r.steps_in_epoch, r.epoch_loss, dev, r.frames_per_second, format_duration(r.eta_seconds).c_str());
        return buf;
    }

    static std::string epoch_line(const EpochReport& e, std::size_t epochs) {
        char buf[256];
        char dev[48];
        if (std::isfinite(e.dev_loss)) std::snprintf(dev, sizeof dev, "%.5g%s", e.dev_loss, e.best ? " (best)" : "");
        else std::snprintf(dev, sizeof dev, "-");
        const double fps = e.seconds > 0 ? static_cast<double>(e.frames) / e.seconds : 0.0;
        std::snprintf(buf, sizeof buf, "epoch %zu/%zu  train loss %.5g  dev %s  lr %.3g  %zu steps  %.0f frames/s  %s", e.epoch + 1, epochs,
                      e.train_loss, dev, e.lr, e.steps, fps, format_duration(e.seconds).c_str());
        return buf;
    }

    void step(const StepReport& r) {
        epochs_ = r.epochs;
        const auto now = std::chrono::steady_clock::now();
        const double since = std::chrono::duration<double>(now - last_).count();
        if (live_) {
            if (since < interval_ && r.step_in_epoch != r.steps_in_epoch) return;
            std::fprintf(out_, "\r\033[K%s", step_line(r).c_str());
            std::fflush(out_);
            pending_ = true;
        } else {
            if (!started_) {
                started_ = true;
                last_ = now;
                return;
            }
            if (since < plain_interval_) return;
            std::fprintf(out_, "%s\n", step_line(r).c_str());
            std::fflush(out_);
        }
        last_ = now;
    }

    void epoch(const EpochReport& e) {
        if (live_ && pending_) std::fprintf(out_, "\r\033[K");
        pending_ = false;
        std::fprintf(out_, "%s\n", epoch_line(e, epochs_).c_str());
        std::fflush(out_);
    }

private:
    std::FILE* out_;
    bool live_;
    double interval_, plain_interval_;
    std::size_t epochs_ = 0;
    bool pending_ = false, started_ = false;
    std::chrono::steady_clock::time_point last_{};
};

}  // namespace envmotion::train

#endif
