# SplitMix64 and the initial weights of envmotion's C++ trainer (nn::random_lstm_dense), bit for bit.
# SPDX-License-Identifier: MIT
"""The random numbers envmotion's C++ side uses, reproduced in Python.

``SplitMix64`` is ``envmotion::nn::detail::SplitMix64`` (include/envmotion/nn/params.hpp);
``random_lstm_dense`` is ``nn::random_lstm_dense(..., RandomInit::pytorch_default)``, the initial
weights of ``envmotion train`` for a seed, so the C++ and the Python trainer start from the same
weights without exchanging a file. ``uniform_block`` draws n values at once (vectorised: the i-th
draw of SplitMix64 depends only on the state plus i times its increment).
"""
import numpy as np

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


def _mix(z):
    """The output function on uint64 numpy arrays (wraps modulo 2^64 like C++)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


class SplitMix64:
    def __init__(self, seed):
        self.s = int(seed) & MASK

    def next(self):
        self.s = (self.s + GOLDEN) & MASK
        z = self.s
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    def uniform(self, lo=0.0, hi=1.0):
        u = float(self.next() >> 11) * 2.0 ** -53
        return lo + (hi - lo) * u

    def uniform_block(self, n, lo, hi):
        """n draws of uniform(lo, hi) as float64, advancing the state by n."""
        with np.errstate(over="ignore"):
            steps = np.arange(1, n + 1, dtype=np.uint64) * np.uint64(GOLDEN)
            z = _mix(np.uint64(self.s) + steps)
        self.s = (self.s + n * GOLDEN) & MASK
        u = (z >> np.uint64(11)).astype(np.float64) * 2.0 ** -53
        return lo + (hi - lo) * u


def random_lstm_dense(n_in, hidden, n_out, seed):
    """The six tensors (PyTorch state_dict names and shapes, float32) of
    nn::random_lstm_dense(n_in, hidden, n_out, seed, RandomInit::pytorch_default): every value
    uniform in [-1/sqrt(hidden), 1/sqrt(hidden)], drawn in row-major order, tensor after tensor."""
    rng = SplitMix64((int(seed) * 0x2545F4914F6CDD1D + 1) & MASK)
    k = 1.0 / np.sqrt(float(hidden))
    g = 4 * hidden
    out = {}
    for name, shape in (("lstm.weight_ih_l0", (g, n_in)), ("lstm.weight_hh_l0", (g, hidden)),
                        ("lstm.bias_ih_l0", (g,)), ("lstm.bias_hh_l0", (g,)),
                        ("linear.weight", (n_out, hidden)), ("linear.bias", (n_out,))):
        n = int(np.prod(shape))
        out[name] = rng.uniform_block(n, -k, k).astype(np.float32).reshape(shape)
    return out


def self_test_inputs(n_in, steps, seed):
    """The inputs of io::make_self_test(params, steps, seed): per input k a sine of frequency
    U(0.05, 0.5) and phase U(0, 6.283), sampled at t = 0 .. steps - 1; float32 [steps, n_in]."""
    rng = SplitMix64(seed)
    freq, phase = [], []
    for _ in range(n_in):
        freq.append(rng.uniform(0.05, 0.5))
        phase.append(rng.uniform(0.0, 6.283))
    t = np.arange(steps, dtype=np.float64)[:, None]
    return np.sin(np.asarray(freq)[None, :] * t + np.asarray(phase)[None, :]).astype(np.float32)
