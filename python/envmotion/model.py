# envmotion.model: the LSTM + Dense network in PyTorch (per-stream resets inside a window) and the loss weights.
# SPDX-License-Identifier: MIT
"""The network ``envmotion train`` trains and the runtime runs: one LSTM layer (PyTorch gate
order i, f, g, o) and one dense layer, for truncated BPTT over windows of several streams whose
sequences start at different frames.

``LstmDense.forward(x, h, c, keep)`` runs a window x [T, B, In] from the carried state h, c
[B, H]; keep [T, B, 1] is 0 where a stream starts a new sequence (its state is zeroed before that
frame, so no gradient crosses it) and 1 elsewhere. The window is cut at the frames where any stream
restarts and each piece runs through ``nn.LSTM``'s own kernel (2.2x the speed of a per-frame loop of
the same equations with OpenBLAS; the cut pieces give the same values). Parameters are named as ``nn.LSTM`` + ``nn.Linear`` (``lstm.weight_ih_l0`` ...
``linear.bias``), the names of the .emw file.

``channel_weights`` is ``train::channel_weights``: per output channel the loss weight (joint
weight, root height weight, contact weight), times the target's variance unless the loss is in
normalised units, so the loss is in the encoding's own units (radians^2 for expmap, metres^2).
"""
import numpy as np
import torch
from torch import nn


class LstmDense(nn.Module):
    def __init__(self, n_in, hidden, n_out):
        super().__init__()
        self.lstm = nn.LSTM(n_in, hidden)
        self.linear = nn.Linear(hidden, n_out)

    @property
    def dims(self):
        return self.lstm.input_size, self.lstm.hidden_size, self.linear.out_features

    def load_numpy(self, sd):
        """Copies a numpy state dict (the .emw tensor names) into the parameters."""
        with torch.no_grad():
            own = dict(self.named_parameters())
            for k, v in sd.items():
                if k not in own:
                    raise KeyError("unknown parameter '%s' (expected %s)" % (k, ", ".join(own)))
                if tuple(own[k].shape) != tuple(np.shape(v)):
                    raise ValueError("parameter '%s': expected shape %s, found %s" % (k, list(own[k].shape), list(np.shape(v))))
                own[k].copy_(torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32)))

    def numpy_state(self):
        return {k: v.detach().cpu().numpy().copy() for k, v in self.named_parameters()}

    def forward(self, x, h, c, keep):
        # Cut the window where any stream starts a new sequence and run each piece through
        # nn.LSTM's own kernel from the carried state, zeroed for the streams that restart.
        T = x.shape[0]
        cuts = [0] + [int(t) for t in torch.nonzero((keep[1:, :, 0] == 0).any(dim=1)).flatten() + 1] + [T]
        h, c = h.unsqueeze(0), c.unsqueeze(0)
        outs = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            h = h * keep[a].unsqueeze(0)
            c = c * keep[a].unsqueeze(0)
            hs, (h, c) = self.lstm(x[a:b], (h, c))
            outs.append(hs)
        hs = outs[0] if len(outs) == 1 else torch.cat(outs)
        return self.linear(hs), h.squeeze(0), c.squeeze(0)


def channel_weights(target_joints, vpj, target_dim, target_std, root_height_weight=1.0, contact_weight=1.0,
                    joint_weights=(), normalised_units=False, contact_channels=0):
    """train::channel_weights (same checks and messages). Returns float64 [target_dim]."""
    J = len(target_joints)
    if J * vpj + 1 + contact_channels != target_dim:
        raise ValueError("train::channel_weights: %d joints x %d values + root height%s should be %d target channels, found %d"
                         % (J, vpj, (" + %d contacts" % contact_channels) if contact_channels else "",
                            J * vpj + 1 + contact_channels, target_dim))
    if not (contact_weight >= 0.0) or not np.isfinite(contact_weight):
        raise ValueError("train::channel_weights: contact_weight must be a finite number >= 0, found %g" % contact_weight)
    if len(target_std) != target_dim:
        raise ValueError("train::channel_weights: expected %d target standard deviations, found %d" % (target_dim, len(target_std)))
    if not (root_height_weight >= 0.0) or not np.isfinite(root_height_weight):
        raise ValueError("train::channel_weights: root_height_weight must be a finite number >= 0, found %g" % root_height_weight)
    joint_w = [1.0] * J
    for name, w in joint_weights:
        if name not in target_joints:
            raise ValueError("train::channel_weights: joint weight for '%s': no such target joint (known: %s)"
                             % (name, ", ".join(target_joints)))
        if not (w >= 0.0) or not np.isfinite(w):
            raise ValueError("train::channel_weights: joint weight for '%s' must be a finite number >= 0, found %g" % (name, w))
        joint_w[target_joints.index(name)] = float(w)
    out = np.zeros(target_dim, np.float64)
    for k in range(target_dim):
        base = contact_weight if k >= J * vpj + 1 else root_height_weight if k == J * vpj else joint_w[k // vpj]
        s = float(target_std[k])
        out[k] = base if normalised_units else base * s * s
    return out
