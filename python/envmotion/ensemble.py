# envmotion.ensemble: K trained models of one shape as ONE wider LSTM that outputs their mean.
# SPDX-License-Identifier: MIT
"""An ensemble of K models (same inputs, outputs, hidden size H and normalisation; e.g. the same
training command with K seeds) written as one ordinary ``.emw`` model with hidden size K*H:

- gate q of member m takes rows q*K*H + m*H ... + H of ``weight_ih`` / ``bias_*`` (PyTorch's gate
  order i, f, g, o is kept per block),
- ``weight_hh`` is block diagonal (member m's hidden units only feed member m's gates),
- the dense layer is ``[W_1 ... W_K] / K`` and the mean of the biases,

so its output is exactly the mean of the members' outputs (normalised; the de-normalisation is the
same affine map for every member, so the de-normalised outputs are averaged too). It is an
ordinary ``.emw``: any reader runs it as a plain LSTM of K*H units. The C++ runtime (and so the C
ABI and the Python bindings) finds the block-diagonal recurrence at load
(``runtime::split_block_diagonal``) and steps the K members separately, without the zero blocks:
K times fewer recurrent weights per step.

``python3 -m envmotion.ensemble --out E.emw A.emw B.emw ...``: the merged model, stored as bf16
when every member is bf16 and K is a power of two (the 1/K scaling is then exact), else f32 (or
``--dtype``); the metadata is the first member's with ``training`` replaced by
``{"ensemble": K, "members": [each member's file name and training metadata]}`` and without the
members' declared output filter and foot-lock settings (``smoothing``, ``foot_lock``: the mean of
K networks flickers less than each, so their settings are not the ensemble's; members may declare
different ones; ``envmotion nn smoothing`` / ``nn foot-lock`` declare the ensemble's); the self-test block
is the first member's inputs with the merged model's outputs computed by PyTorch (``envmotion nn
verify`` then checks the C++ runtime against it). Needs numpy; torch for the self-test.
"""
import argparse
import os
import sys

import numpy as np

from . import emw


def ensemble_state_dict(state_dicts):
    """The merged state dict (float32 numpy) of K state dicts of one shape (see the module doc)."""
    if not state_dicts:
        raise emw.ModelFileError("ensemble: expected at least one model, found none")
    sds = [emw.numpy_state_dict(sd) for sd in state_dicts]
    n_in, h, out = emw.dims_of(sds[0])
    for i, sd in enumerate(sds[1:], 1):
        if emw.dims_of(sd) != (n_in, h, out):
            raise emw.ModelFileError("ensemble: member %d is %s (in, hidden, out), member 0 is %s"
                                     % (i, list(emw.dims_of(sd)), [n_in, h, out]))
    k = len(sds)
    kh = k * h
    m = {"lstm.weight_ih_l0": np.zeros((4 * kh, n_in), np.float32),
         "lstm.weight_hh_l0": np.zeros((4 * kh, kh), np.float32),
         "lstm.bias_ih_l0": np.zeros(4 * kh, np.float32), "lstm.bias_hh_l0": np.zeros(4 * kh, np.float32),
         "linear.weight": np.zeros((out, kh), np.float32), "linear.bias": np.zeros(out, np.float32)}
    for j, sd in enumerate(sds):
        cols = slice(j * h, (j + 1) * h)
        for q in range(4):
            rows, src = slice(q * kh + j * h, q * kh + (j + 1) * h), slice(q * h, (q + 1) * h)
            m["lstm.weight_ih_l0"][rows] = sd["lstm.weight_ih_l0"][src]
            m["lstm.weight_hh_l0"][rows, cols] = sd["lstm.weight_hh_l0"][src]
            m["lstm.bias_ih_l0"][rows] = sd["lstm.bias_ih_l0"][src]
            m["lstm.bias_hh_l0"][rows] = sd["lstm.bias_hh_l0"][src]
        m["linear.weight"][:, cols] = sd["linear.weight"] / np.float32(k)
        m["linear.bias"] += sd["linear.bias"] / np.float32(k)
    return m


def _check_same(path0, meta0, path, meta):
    """Members must read the same inputs and write the same outputs the same way."""
    for key in sorted(set(meta0) | set(meta)):
        if key in ("training", "producer", "smoothing", "foot_lock"):
            continue
        a, b = meta0.get(key), meta.get(key)
        if key == "normalisation":
            for field in sorted(set(a or {}) | set(b or {})):
                x, y = np.asarray((a or {}).get(field, []), np.float64), np.asarray((b or {}).get(field, []), np.float64)
                if x.shape != y.shape or not np.allclose(x, y, rtol=1e-6, atol=1e-9):
                    raise emw.ModelFileError("ensemble: %s: metadata normalisation.%s differs from %s's (members must be "
                                             "trained on one dataset)" % (path, field, path0))
        elif a != b:
            raise emw.ModelFileError("ensemble: %s: metadata field '%s' differs from %s's: %s against %s"
                                     % (path, key, path0, str(b)[:80], str(a)[:80]))


def ensemble_files(out, paths, dtype=None, tolerance=1e-4):
    """Reads the member files, writes the merged model to ``out``; returns (bytes, dtype, hidden)."""
    models = [emw.read_model(p) for p in paths]
    if not models:
        raise emw.ModelFileError("ensemble: expected at least one member file, found none")
    sd0, meta0, st0, _ = models[0]
    for p, (_, meta, _, _) in zip(paths[1:], models[1:]):
        _check_same(paths[0], meta0, p, meta)
    k = len(models)
    if dtype is None:
        dtype = "bf16" if all(m[3] == "bf16" for m in models) and (k & (k - 1)) == 0 else "f32"
    merged = ensemble_state_dict([m[0] for m in models])
    meta = dict(meta0)
    for key in ("smoothing", "foot_lock"):  # the members' settings, not the ensemble's (see the module's doc)
        meta.pop(key, None)
    meta["training"] = {"ensemble": k, "members": [{"file": os.path.basename(p), "training": m[1].get("training")}
                                                   for p, m in zip(paths, models)]}
    n = emw.write_model(out, merged, dtype=dtype, metadata=meta,
                        self_test_inputs=(st0[0] if st0 is not None else None), tolerance=tolerance)
    return n, dtype, merged["lstm.weight_hh_l0"].shape[1]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m envmotion.ensemble",
                                 description="K .emw models of one shape -> one .emw whose output is their mean")
    ap.add_argument("--out", required=True, help="the merged model file")
    ap.add_argument("--dtype", choices=("f32", "bf16"), help="storage (default: bf16 when every member is and K is a power of two)")
    ap.add_argument("members", nargs="+", help="member .emw files (same shape, inputs, outputs, normalisation)")
    a = ap.parse_args(argv)
    try:
        n, dtype, hidden = ensemble_files(a.out, a.members, a.dtype)
    except (emw.ModelFileError, OSError) as e:
        sys.exit("error: %s" % e)
    print("%s: %d members -> LSTM %d, %s, %d bytes" % (a.out, len(a.members), hidden, dtype, n))


if __name__ == "__main__":
    main()
