// train::TbpttEngine: forward and backward of LSTM + Dense over one truncated-BPTT window of a batch of streams.
// SPDX-License-Identifier: MIT
#ifndef ENVMOTION_TRAIN_TBPTT_HPP
#define ENVMOTION_TRAIN_TBPTT_HPP

#include <envmotion/detail/gcc12_avx512_guard.hpp>
ENVMOTION_GCC12_AVX512_GUARD_BEGIN
#include <Eigen/Core>  // first, inside the guard (see detail/gcc12_avx512_guard.hpp)
ENVMOTION_GCC12_AVX512_GUARD_END
#include <envmotion/config.hpp>
#include <envmotion/error.hpp>
#include <envmotion/train/detail/worker_pool.hpp>
#include <envmotion/train/lstm_dense_net.hpp>
#include <envmotion/train/position_loss.hpp>

#include <cstddef>
#include <string>
#include <vector>

namespace envmotion::train {

/// Weighted squared error of one window: value = sum / weight (0 when weight is 0).
struct LossSum {
    double sum = 0.0;     ///< sum over frames of mask * sum_k w_k (y_k - target_k)^2
    double weight = 0.0;  ///< sum of the frame masks
    double value() const noexcept { return weight > 0.0 ? sum / weight : 0.0; }
};

/// One truncated-BPTT window over `batch` parallel streams of `steps` frames.
///
/// The caller fills, per window, column j = t * batch + b (frame t of stream b):
///   inputs()  [In x steps*batch]   network inputs (already normalised)
///   targets() [Out x steps*batch]  targets in the network's output units
///   mask()    [steps*batch]        frame weight in the loss (1 = counts, 0 = padding)
///   resets()  [steps*batch]        1 = the stream starts a new sequence at this frame: its state
///                                  h, c is zeroed before the frame (and no gradient crosses it)
/// The LSTM state (h, c per stream) is carried from one window to the next (detached: truncated
/// BPTT) and zeroed by reset_state() or a reset flag.
///
/// Per frame (PyTorch nn.LSTM semantics, gates i, f, g, o): gates = Wx x + b_ih + Wh h + b_hh,
/// c' = f c + i g, h' = o tanh(c'), y = Wd h' + bd (Wd (h' * d) + bd with set_dropout); loss = sum_frames mask * sum_k w_k
/// (y_k - target_k)^2 / sum_frames mask, plus the optional velocity term (set_velocity_weights)
/// and position term (set_position_term).
/// Work is split over the pool's threads by hidden units
/// (LSTM) and by frames / output rows (dense layer); large products are Eigen GEMMs over the
/// whole window, the recurrent ones over the batch per step.
template <class T>
class TbpttEngine {
public:
    using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
    using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
    using Map = Eigen::Map<Matrix>;
    using CMap = Eigen::Map<const Matrix>;

    /// Buffers for a network of the given layout; the pool's size must equal layout.parts.
    TbpttEngine(const ParamLayout& layout, std::size_t batch, std::size_t steps, detail::WorkerPool& pool)
        : L_(layout), B_(batch), T_(steps), pool_(pool) {
        if (batch == 0 || steps == 0)
            ENVMOTION_THROW(invalid_argument, "train::TbpttEngine: batch and window must be positive, found batch=" +
                                                  std::to_string(batch) + ", window=" + std::to_string(steps));
        if (pool.size() != layout.parts)
            ENVMOTION_THROW(invalid_argument, "train::TbpttEngine: the pool has " + std::to_string(pool.size()) +
                                                  " threads but the parameter layout was made for " + std::to_string(layout.parts));
        const auto H = static_cast<Eigen::Index>(L_.hidden), G = static_cast<Eigen::Index>(L_.gates());
        const auto N = static_cast<Eigen::Index>(B_ * T_), Bi = static_cast<Eigen::Index>(B_);
        X_.setZero(static_cast<Eigen::Index>(L_.input), N);
        Y_.setZero(static_cast<Eigen::Index>(L_.output), N);
        Tg_.setZero(static_cast<Eigen::Index>(L_.output), N);
        dY_.setZero(static_cast<Eigen::Index>(L_.output), N);
        mask_.setZero(N);
        resets_.assign(B_ * T_, 0);
        Gt_.setZero(G, N);
        dG_.setZero(G, N);
        C_.setZero(H, N);
        Cprev_.setZero(H, N);
        Hout_.setZero(H, N);
        Hprev_.setZero(H, N);
        dHo_.setZero(H, N);
        h_.setZero(H, Bi);
        c_.setZero(H, Bi);
        dhn_.setZero(H, Bi);
        dcn_.setZero(H, Bi);
        partial_.assign(L_.parts, 0.0);
        scratch_.resize(L_.parts);
        for (std::size_t p = 0; p < L_.parts; ++p) {
            const auto n = static_cast<Eigen::Index>(L_.unit_end(p) - L_.unit_begin(p));
            for (auto* m : {&scratch_[p].dh, &scratch_[p].dc, &scratch_[p].tc}) m->setZero(n, Bi);
        }
        weights_.setOnes(static_cast<Eigen::Index>(L_.output));
        velocity_weights_.setZero(static_cast<Eigen::Index>(L_.output));
    }

    std::size_t batch() const noexcept { return B_; }
    std::size_t steps() const noexcept { return T_; }
    const ParamLayout& layout() const noexcept { return L_; }

    Matrix& inputs() noexcept { return X_; }
    Matrix& targets() noexcept { return Tg_; }
    Vector& mask() noexcept { return mask_; }
    std::vector<unsigned char>& resets() noexcept { return resets_; }
    /// Per-output-channel loss weights w_k (default 1).
    Vector& channel_weights() noexcept { return weights_; }
    /// Per-output-channel weights u_k of the velocity term (LossOptions::velocity_weight): the
    /// loss adds, for every frame whose predecessor in its stream is in the same window,
    /// mask_j mask_{j-1} sum_k u_k ((y_jk - y_{j-1,k}) - (t_jk - t_{j-1,k}))^2 (same normalisation).
    /// All zero (the default) = no velocity term. Allocates the residual buffer on first use.
    void set_velocity_weights(const Vector& u) {
        if (u.size() != static_cast<Eigen::Index>(L_.output))
            ENVMOTION_THROW(dimension_error, "train::TbpttEngine: expected " + std::to_string(L_.output) +
                                                 " velocity weights, found " + std::to_string(u.size()));
        velocity_weights_ = u;
        velocity_on_ = (u.array() != T(0)).any();
        if (velocity_on_) R_.setZero(static_cast<Eigen::Index>(L_.output), static_cast<Eigen::Index>(B_ * T_));
    }
    const Vector& velocity_weights() const noexcept { return velocity_weights_; }
    /// The position term (LossOptions::position_weight) added to every unpadded frame's loss,
    /// with its gradient, and its cross-frame part (position_velocity_weight) to every frame
    /// whose predecessor in its stream is in the same window, as the velocity term; nullptr (the
    /// default) or a term that is off = none. The engine keeps the pointer: the term must
    /// outlive it or be unset. Allocates the position buffers when the cross-frame part is on.
    void set_position_term(const PositionTerm* term) {
        position_ = (term && term->on()) ? term : nullptr;
        position_velocity_on_ = position_ && position_->velocity_on();
        if (position_velocity_on_) {
            const auto rows = static_cast<Eigen::Index>(3 * position_->measured_count()), cols = static_cast<Eigen::Index>(B_ * T_);
            Pp_.setZero(rows, cols);
            Pt_.setZero(rows, cols);
            Pg_.setZero(rows, cols);
        }
    }
    const PositionTerm* position_term() const noexcept { return position_; }
    /// Dropout on the LSTM output before the dense layer (training only): with it on, run()
    /// computes y = Wd (h' * d) + bd with d = dropout_mask() [H x steps*batch], which the caller
    /// fills before every run (0 for a dropped unit, 1 / (1 - p) for a kept one), and the
    /// gradient flows through the same d; the carried state h' itself is not masked. Off (the
    /// default): no mask. Allocates the two buffers when switched on.
    void set_dropout(bool on) {
        dropout_on_ = on;
        const auto H = static_cast<Eigen::Index>(L_.hidden), N = static_cast<Eigen::Index>(B_ * T_);
        if (on && D_.size() == 0) {
            D_.setOnes(H, N);
            Hd_.setZero(H, N);
        }
    }
    bool dropout() const noexcept { return dropout_on_; }
    Matrix& dropout_mask() noexcept { return D_; }
    /// Network outputs of the last run [Out x steps*batch].
    const Matrix& outputs() const noexcept { return Y_; }
    /// Carried state [H x batch] (column b = stream b).
    Matrix& hidden_state() noexcept { return h_; }
    Matrix& cell_state() noexcept { return c_; }
    void reset_state() noexcept {
        h_.setZero();
        c_.setZero();
    }

    /// Forward over the window from the carried state (which it then advances); with grads
    /// (layout().size() scalars, overwritten) also the backward pass. Returns the loss.
    LossSum run(const T* params, T* grads) {
        LossSum ls;
        ls.weight = static_cast<double>(mask_.sum());
        const T inv_n = ls.weight > 0.0 ? T(1) / static_cast<T>(ls.weight) : T(0);
        pool_.run([&](std::size_t p) { region(p, params, grads, inv_n); });
        for (double v : partial_) ls.sum += v;
        return ls;
    }

private:
    struct Scratch {
        Eigen::Array<T, Eigen::Dynamic, Eigen::Dynamic> dh, dc, tc;
    };

    void region(std::size_t p, const T* params, T* grads, T inv_n) noexcept {
        using Eigen::Index;
        const Index In = static_cast<Index>(L_.input), H = static_cast<Index>(L_.hidden), G = static_cast<Index>(L_.gates()),
                    Out = static_cast<Index>(L_.output), B = static_cast<Index>(B_), N = static_cast<Index>(B_ * T_);
        const Index k0 = static_cast<Index>(L_.unit_begin(p)), n = static_cast<Index>(L_.unit_end(p)) - k0;
        const Index r0 = 4 * k0, nr = 4 * n;
        const std::size_t P = L_.parts;
        CMap Wx(params + L_.off_wx(), G, In), Wh(params + L_.off_wh(), G, H), Wd(params + L_.off_wd(), Out, H);
        Eigen::Map<const Vector> bih(params + L_.off_bih(), G), bhh(params + L_.off_bhh(), G), bd(params + L_.off_bd(), Out);

        // Input projection for the whole window, this thread's gate rows.
        Gt_.middleRows(r0, nr).noalias() = Wx.middleRows(r0, nr) * X_;
        Gt_.middleRows(r0, nr).colwise() += bih.segment(r0, nr) + bhh.segment(r0, nr);
        for (Index b = 0; b < B; ++b) {
            const bool z = resets_[static_cast<std::size_t>(b)] != 0;
            if (z) {
                Hprev_.col(b).segment(k0, n).setZero();
                Cprev_.col(b).segment(k0, n).setZero();
            } else {
                Hprev_.col(b).segment(k0, n) = h_.col(b).segment(k0, n);
                Cprev_.col(b).segment(k0, n) = c_.col(b).segment(k0, n);
            }
        }
        pool_.barrier();
        for (std::size_t t = 0; t < T_; ++t) {
            const Index c0 = static_cast<Index>(t) * B;
            Gt_.block(r0, c0, nr, B).noalias() += Wh.middleRows(r0, nr) * Hprev_.middleCols(c0, B);
            auto gi = Gt_.block(r0, c0, n, B).array();
            auto gf = Gt_.block(r0 + n, c0, n, B).array();
            auto gg = Gt_.block(r0 + 2 * n, c0, n, B).array();
            auto go = Gt_.block(r0 + 3 * n, c0, n, B).array();
            gi = gi.logistic();
            gf = gf.logistic();
            gg = gg.tanh();
            go = go.logistic();
            auto c = C_.block(k0, c0, n, B).array();
            c = gf * Cprev_.block(k0, c0, n, B).array() + gi * gg;
            Hout_.block(k0, c0, n, B).array() = go * c.tanh();
            if (t + 1 < T_) {
                const Index c1 = c0 + B;
                for (Index b = 0; b < B; ++b) {
                    if (resets_[static_cast<std::size_t>(c1 + b)]) {
                        Hprev_.col(c1 + b).segment(k0, n).setZero();
                        Cprev_.col(c1 + b).segment(k0, n).setZero();
                    } else {
                        Hprev_.col(c1 + b).segment(k0, n) = Hout_.col(c0 + b).segment(k0, n);
                        Cprev_.col(c1 + b).segment(k0, n) = C_.col(c0 + b).segment(k0, n);
                    }
                }
            } else {
                h_.middleRows(k0, n) = Hout_.block(k0, c0, n, B);
                c_.middleRows(k0, n) = C_.block(k0, c0, n, B);
            }
            pool_.barrier();
        }

        // Dense layer and loss over this thread's frames.
        const auto [f0u, f1u] = detail::split_range(static_cast<std::size_t>(N), P, p);
        const Index f0 = static_cast<Index>(f0u), nf = static_cast<Index>(f1u - f0u);
        if (dropout_on_) Hd_.middleCols(f0, nf) = Hout_.middleCols(f0, nf).cwiseProduct(D_.middleCols(f0, nf));
        const Matrix& Hd = dropout_on_ ? Hd_ : Hout_;  // what the dense layer sees
        Y_.middleCols(f0, nf).noalias() = Wd * Hd.middleCols(f0, nf);
        Y_.middleCols(f0, nf).colwise() += bd;
        double loss = 0.0;
        for (Index j = f0; j < f0 + nf; ++j) {
            const T m = mask_[j];
            if (m == T(0)) {
                dY_.col(j).setZero();
                continue;
            }
            const auto d = (Y_.col(j) - Tg_.col(j)).array();
            loss += static_cast<double>(m * (weights_.array() * d * d).sum());
            dY_.col(j).array() = (T(2) * m * inv_n) * weights_.array() * d;
            if (position_)
                loss += static_cast<double>(m) * position_->add(Y_.col(j).data(), Tg_.col(j).data(), m * inv_n, dY_.col(j).data(),
                                                                position_velocity_on_ ? Pp_.col(j).data() : nullptr,
                                                                position_velocity_on_ ? Pt_.col(j).data() : nullptr);
        }
        if (velocity_on_ || position_velocity_on_) loss += velocity_term(f0, nf, inv_n);
        partial_[p] = loss;
        if (grads == nullptr) return;
        pool_.barrier();

        Map dWx(grads + L_.off_wx(), G, In), dWh(grads + L_.off_wh(), G, H), dWd(grads + L_.off_wd(), Out, H);
        Eigen::Map<Vector> dbih(grads + L_.off_bih(), G), dbhh(grads + L_.off_bhh(), G), dbd(grads + L_.off_bd(), Out);
        {
            const auto [o0u, o1u] = detail::split_range(static_cast<std::size_t>(Out), P, p);
            const Index o0 = static_cast<Index>(o0u), no = static_cast<Index>(o1u - o0u);
            if (no > 0) {
                dWd.middleRows(o0, no).noalias() = dY_.middleRows(o0, no) * Hd.transpose();
                // Column by column (not rowwise().sum(), whose vectorisation follows the
                // destination's address and would make results depend on allocation).
                dbd.segment(o0, no).setZero();
                for (Index j = 0; j < N; ++j) dbd.segment(o0, no) += dY_.col(j).segment(o0, no);
            }
        }
        dHo_.middleRows(k0, n).noalias() = Wd.middleCols(k0, n).transpose() * dY_;
        if (dropout_on_) dHo_.middleRows(k0, n).array() *= D_.middleRows(k0, n).array();
        Scratch& s = scratch_[p];
        dhn_.middleRows(k0, n).setZero();
        dcn_.middleRows(k0, n).setZero();
        for (std::size_t tt = T_; tt-- > 0;) {
            const Index c0 = static_cast<Index>(tt) * B;
            const auto gi = Gt_.block(r0, c0, n, B).array();
            const auto gf = Gt_.block(r0 + n, c0, n, B).array();
            const auto gg = Gt_.block(r0 + 2 * n, c0, n, B).array();
            const auto go = Gt_.block(r0 + 3 * n, c0, n, B).array();
            s.dh = dHo_.block(k0, c0, n, B).array() + dhn_.middleRows(k0, n).array();
            s.tc = C_.block(k0, c0, n, B).array().tanh();
            s.dc = dcn_.middleRows(k0, n).array() + s.dh * go * (T(1) - s.tc * s.tc);
            dG_.block(r0, c0, n, B).array() = s.dc * gg * gi * (T(1) - gi);
            dG_.block(r0 + n, c0, n, B).array() = s.dc * Cprev_.block(k0, c0, n, B).array() * gf * (T(1) - gf);
            dG_.block(r0 + 2 * n, c0, n, B).array() = s.dc * gi * (T(1) - gg * gg);
            dG_.block(r0 + 3 * n, c0, n, B).array() = s.dh * s.tc * go * (T(1) - go);
            dcn_.middleRows(k0, n).array() = s.dc * gf;
            for (Index b = 0; b < B; ++b)
                if (resets_[static_cast<std::size_t>(c0 + b)]) dcn_.col(b).segment(k0, n).setZero();
            pool_.barrier();
            if (tt > 0) {
                dhn_.middleRows(k0, n).noalias() = Wh.middleCols(k0, n).transpose() * dG_.middleCols(c0, B);
                for (Index b = 0; b < B; ++b)
                    if (resets_[static_cast<std::size_t>(c0 + b)]) dhn_.col(b).segment(k0, n).setZero();
            }
        }
        dWx.middleRows(r0, nr).noalias() = dG_.middleRows(r0, nr) * X_.transpose();
        dWh.middleRows(r0, nr).noalias() = dG_.middleRows(r0, nr) * Hprev_.transpose();
        dbih.segment(r0, nr).setZero();
        for (Index j = 0; j < N; ++j) dbih.segment(r0, nr) += dG_.col(j).segment(r0, nr);
        dbhh.segment(r0, nr) = dbih.segment(r0, nr);
    }

    /// Frame j's predecessor in its stream is j - B, inside this window, when neither is padding
    /// and the stream did not start a new sequence at j.
    bool has_predecessor(Eigen::Index j) const noexcept {
        const auto B = static_cast<Eigen::Index>(B_);
        return j >= B && mask_[j] != T(0) && mask_[j - B] != T(0) && resets_[static_cast<std::size_t>(j)] == 0;
    }

    /// The velocity term of frames [f0, f0 + nf): v_j = (y_j - y_{j-B}) - (t_j - t_{j-B}), the
    /// residual's frame-to-frame change, loss m_j m_{j-B} sum_k u_k v_jk^2. Its gradient reaches
    /// frame j from v_j and v_{j+B}, so every thread first turns its frames' dY (2 m w d / n, from
    /// the position term) back into residuals in R_, and after a barrier adds both contributions.
    /// The position term's cross-frame part the same way on the measured joints' positions,
    /// which the loss loop stored in Pp_ / Pt_ before the barrier: dL/dp of each frame into Pg_,
    /// then through the frame's forward kinematics into its dY.
    double velocity_term(Eigen::Index f0, Eigen::Index nf, T inv_n) noexcept {
        using Eigen::Index;
        const Index B = static_cast<Index>(B_), N = static_cast<Index>(B_ * T_);
        if (velocity_on_)
            for (Index j = f0; j < f0 + nf; ++j) R_.col(j) = Y_.col(j) - Tg_.col(j);
        pool_.barrier();
        double loss = 0.0;
        if (position_velocity_on_) loss += position_velocity_term(f0, nf, inv_n);
        if (!velocity_on_) return loss;
        const auto u = velocity_weights_.array();
        for (Index j = f0; j < f0 + nf; ++j) {
            if (has_predecessor(j)) {
                const T mm = mask_[j] * mask_[j - B];
                const auto v = (R_.col(j) - R_.col(j - B)).array();
                loss += static_cast<double>(mm * (u * v * v).sum());
                dY_.col(j).array() += (T(2) * mm * inv_n) * u * v;
            }
            if (j + B < N && has_predecessor(j + B)) {
                const T mm = mask_[j + B] * mask_[j];
                dY_.col(j).array() -= (T(2) * mm * inv_n) * u * (R_.col(j + B) - R_.col(j)).array();
            }
        }
        return loss;
    }

    double position_velocity_term(Eigen::Index f0, Eigen::Index nf, T inv_n) noexcept {
        using Eigen::Index;
        const Index B = static_cast<Index>(B_), N = static_cast<Index>(B_ * T_);
        const double w = position_->velocity_weight(), in = static_cast<double>(inv_n);
        double loss = 0.0;
        for (Index j = f0; j < f0 + nf; ++j) {
            auto g = Pg_.col(j);
            g.setZero();
            bool any = false;
            if (has_predecessor(j)) {
                const double mm = static_cast<double>(mask_[j] * mask_[j - B]);
                const auto v = (Pp_.col(j) - Pp_.col(j - B)) - (Pt_.col(j) - Pt_.col(j - B));
                loss += mm * w * v.squaredNorm();
                g += (2.0 * mm * w * in) * v;
                any = true;
            }
            if (j + B < N && has_predecessor(j + B)) {
                const double mm = static_cast<double>(mask_[j + B] * mask_[j]);
                g -= (2.0 * mm * w * in) * ((Pp_.col(j + B) - Pp_.col(j)) - (Pt_.col(j + B) - Pt_.col(j)));
                any = true;
            }
            if (any) position_->add_position_gradient(Y_.col(j).data(), g.data(), T(1), dY_.col(j).data());
        }
        return loss;
    }

    ParamLayout L_;
    std::size_t B_, T_;
    detail::WorkerPool& pool_;
    Matrix X_, Y_, Tg_, dY_, Gt_, dG_, C_, Cprev_, Hout_, Hprev_, dHo_, h_, c_, dhn_, dcn_;
    Matrix R_;       // residuals y - t (velocity term only)
    Matrix D_, Hd_;  // dropout mask and the masked LSTM output (dropout only)
    // Measured joints' positions, predicted / target, and dL/dp (position velocity only).
    Eigen::MatrixXd Pp_, Pt_, Pg_;
    bool position_velocity_on_ = false;
    bool dropout_on_ = false;
    Vector mask_, weights_, velocity_weights_;
    bool velocity_on_ = false;
    const PositionTerm* position_ = nullptr;
    std::vector<unsigned char> resets_;
    std::vector<double> partial_;
    std::vector<Scratch> scratch_;
};

}  // namespace envmotion::train

#endif
