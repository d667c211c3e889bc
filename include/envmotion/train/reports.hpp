// train reports: what the trainer reports after every update and every epoch (StepReport, EpochReport).
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_REPORTS_HPP
#define ENVMOTION_TRAIN_REPORTS_HPP

// Apart from trainer.hpp so that what only reads them (progress.hpp, loss_curve.hpp) does not pull in
// the trainer, the dataset builder and the network code (the header check of each went 11 -> 1 CPU s).
#include <cstddef>
#include <limits>

namespace envmotion::train {

/// Reported after every update.
struct StepReport {
    std::size_t epoch = 0, epochs = 0;  ///< 0-based epoch, total
    std::size_t step = 0;               ///< global update count (1-based, after this one)
    std::size_t step_in_epoch = 0, steps_in_epoch = 0;
    double loss = 0.0;                                           ///< this window's loss
    double epoch_loss = 0.0;                                     ///< running mean over the epoch so far
    double dev_loss = std::numeric_limits<double>::quiet_NaN();  ///< last epoch's (NaN before the first)
    double lr = 0.0, grad_norm = 0.0;
    double frames_per_second = 0.0;  ///< training frames (mask > 0) per wall second, this epoch
    double eta_seconds = 0.0;        ///< estimate for the remaining epochs
};

/// Reported after every epoch (also the checkpointed history).
struct EpochReport {
    std::size_t epoch = 0;  ///< 0-based
    double train_loss = 0.0;
    double dev_loss = std::numeric_limits<double>::quiet_NaN();
    double lr = 0.0;  ///< at the epoch's last update
    double seconds = 0.0;
    std::size_t frames = 0, steps = 0;
    bool best = false;  ///< best dev loss so far
};

}  // namespace envmotion::train

#endif
