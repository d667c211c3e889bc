# envmotion.train: the PyTorch trainer (one process, or DistributedDataParallel under torchrun) writing .emw models.
# SPDX-License-Identifier: MIT
"""Trains envmotion's LSTM + Dense on an .emds dataset with PyTorch, as ``envmotion train`` does
in C++ (include/envmotion/train/trainer.hpp), and writes an .emw model the C++ runtime drives.

    /usr/bin/python3 -m envmotion.train --data D.emds --hidden 256 --epochs 20 --out M.emw
    torchrun --standalone --nproc_per_node K -m envmotion.train --data D.emds ... --out M.emw

Same algorithm, options and defaults as the C++ trainer: the same initial weights for a seed
(SplitMix64, PyTorch's default uniform init), the same epochs (shuffle, sequences, streams, windows
of ``--window`` frames, state carried per stream and zeroed at a sequence start), the same loss
(per-channel weights: ``--joint-weight``, ``--root-weight``, ``--contact-weight`` Brier score on
the contact outputs, variance-scaled unless ``--normalised-loss``), gradient-norm clipping, Adam and
learning-rate schedule (cosine down to ``--lr-final`` x lr by default), dev loss after every epoch,
best-dev model, early stopping, a checkpoint after every epoch (``--resume``).

Under torchrun (WORLD_SIZE > 1) each of the K processes takes batch / K of the streams (a
contiguous block) and reads only their rows of the memory-mapped dataset; the loss of each is
scaled so DistributedDataParallel's gradient average equals the one-process gradient of the whole
batch: K processes train the same model as one process with the same --batch. Backend gloo on
CPU, NCCL with CUDA (``--device``). Rank 0 prints progress to stderr, writes checkpoints, the model
and a JSON summary on stdout.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

from . import data as emdata
from . import emw
from .rng import random_lstm_dense, self_test_inputs

OPTION_HELP = "see docs/python.md and `envmotion train --help` (same options)"


# train::default_position_joints: the legs of the hips-relative lower-body MPJPE.
DEFAULT_POSITION_JOINTS = ["LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"]


class PositionTerm:
    """train::PositionTerm: per frame, weight * sum over the measured joints of the squared
    distance (metres) between their positions by forward kinematics of the predicted and of the
    target rotations (expmap, de-normalised), from the root at the origin; autograd gives the
    gradient the C++ trainer computes analytically. Computed in float64, as the C++ side. Its
    cross-frame part (velocity_weight) matches those joints' frame-to-frame displacements."""

    def __init__(self, torch, ds, weight, joints, device, velocity_weight=0.0):
        self.torch = torch
        names, parents = list(ds.target_joints), list(ds.target_parents)

        def bad(what):
            raise ValueError("train::PositionTerm: " + what)
        if not (weight >= 0.0) or not math.isfinite(weight):
            bad("position_weight must be a finite number >= 0, found %g" % weight)
        if not (velocity_weight >= 0.0) or not math.isfinite(velocity_weight):
            bad("position_velocity_weight must be a finite number >= 0, found %g" % velocity_weight)
        on, meas = set(), set()
        for m in joints:
            if m not in names:
                bad("the target skeleton has no joint '%s'" % m)
            j = names.index(m)
            meas.add(j)
            while j >= 0:
                on.add(j)
                j = parents[j]
        chain = sorted(on)
        slot = {j: i for i, j in enumerate(chain)}
        self.parent = [slot[parents[j]] if parents[j] >= 0 else -1 for j in chain]
        self.measured = [i for i, j in enumerate(chain) if j in meas]
        self.weight = weight
        self.velocity_weight = velocity_weight
        ch = [3 * j + k for j in chain for k in range(3)]
        f64 = torch.float64
        self.ch = torch.tensor(ch, dtype=torch.long, device=device)
        self.mean = torch.tensor(np.asarray(ds.target_mean, np.float64)[ch], dtype=f64, device=device).reshape(-1, 3)
        self.std = torch.tensor(np.asarray(ds.target_std, np.float64)[ch], dtype=f64, device=device).reshape(-1, 3)
        self.offset = torch.tensor([ds.target_offsets[j] for j in chain], dtype=f64, device=device)

    def positions(self, y):
        t = self.torch
        v = y.index_select(-1, self.ch).double().reshape(y.shape[:-1] + (-1, 3)) * self.std + self.mean
        th2 = (v * v).sum(-1, keepdim=True).unsqueeze(-1)
        th = th2.clamp_min(1e-24).sqrt()
        small = th2 < 1e-8
        a = t.where(small, 1.0 - th2 / 6.0, t.sin(th) / th)
        b = t.where(small, 0.5 - th2 / 24.0, (1.0 - t.cos(th)) / th2.clamp_min(1e-24))
        z = t.zeros_like(v[..., 0])
        K = t.stack([t.stack([z, -v[..., 2], v[..., 1]], -1), t.stack([v[..., 2], z, -v[..., 0]], -1),
                     t.stack([-v[..., 1], v[..., 0], z], -1)], -2)
        R = t.eye(3, dtype=v.dtype, device=v.device) + a * K + b * (K @ K)
        W, p = [], []
        for i, q in enumerate(self.parent):
            if q < 0:
                W.append(R[..., i, :, :])
                p.append(t.zeros_like(v[..., i, :]))
            else:
                W.append(W[q] @ R[..., i, :, :])
                p.append(p[q] + (W[q] @ self.offset[i].unsqueeze(-1)).squeeze(-1))
        return t.stack([p[i] for i in self.measured], -2)

    def on(self):
        return self.weight > 0 or self.velocity_weight > 0

    def __call__(self, y, tg, m, keep):
        """The term's sum over a window: y, tg (steps, batch, Out), m the mask (steps, batch),
        keep (steps, batch) 0 where a sequence starts; float64. Per frame weight * |p - q|^2,
        and per pair of a stream's consecutive unpadded frames, no sequence starting at the
        second, velocity_weight * |dp - dq|^2 (TbpttEngine::position_velocity_term)."""
        p, q = self.positions(y), self.positions(tg)
        S = 0.0
        if self.weight > 0:
            e = p - q
            S = S + (m.double() * self.weight * (e * e).sum((-1, -2))).sum()
        if self.velocity_weight > 0:
            v = (p[1:] - p[:-1]) - (q[1:] - q[:-1])
            pair = (m[1:] * m[:-1] * keep[1:]).double()
            S = S + (pair * self.velocity_weight * (v * v).sum((-1, -2))).sum()
        return S


class Options:
    def __init__(self, **kw):
        self.hidden = 256
        self.epochs = 10
        self.window = 30
        self.batch = 32
        self.threads = 1            # torch / BLAS threads per process
        self.seed = 1
        self.lr = 1e-3
        self.lr_schedule = "cosine"
        self.lr_final = 0.1
        self.lr_gamma = 0.9
        self.warmup = 0
        self.beta1, self.beta2, self.eps = 0.9, 0.999, 1e-8
        self.clip = 1.0
        self.patience = 0
        self.min_delta = 0.0
        self.keep_best = True
        self.sequence_windows = 0
        self.packing = "even"
        self.max_steps = 0
        self.root_weight = 1.0
        self.contact_weight = 1.0
        self.velocity_weight = 0.0
        self.position_weight = 0.0
        self.position_velocity_weight = 0.0
        self.position_joints = []   # empty = DEFAULT_POSITION_JOINTS
        self.joint_weights = []
        self.normalised_loss = False
        self.device = "auto"
        for k, v in kw.items():
            if not hasattr(self, k):
                raise TypeError("unknown option '%s'" % k)
            setattr(self, k, v)


def learning_rate(o, step, epoch, progress):
    """train::learning_rate."""
    lr = o.lr
    if o.lr_schedule == "cosine":
        x = min(max(progress, 0.0), 1.0)
        lr = o.lr * (o.lr_final + (1.0 - o.lr_final) * 0.5 * (1.0 + math.cos(3.141592653589793 * x)))
    elif o.lr_schedule == "exponential":
        lr = o.lr * o.lr_gamma ** epoch
    if o.warmup > 0 and step < o.warmup:
        lr *= (step + 1) / o.warmup
    return lr


def window_frames(streams, steps, window):
    """Frames (mask 1) of every window of a plan, over all streams: a stream's sequences lie end
    to end, so stream b fills min(window, max(0, L_b - s * window)) frames of window s."""
    loads = [sum(n for _, n in s) for s in streams]
    return [sum(min(window, max(0, L - s * window)) for L in loads) for s in range(steps)]


def _with_probe_class():
    import torch

    class WithProbe(torch.nn.Module):
        """The network plus one scalar parameter outside the optimiser whose gradient carries the loss."""

        def __init__(self, net):
            super().__init__()
            self.net = net
            self.probe = torch.nn.Parameter(torch.zeros(()))

        def forward(self, x, h, c, keep):
            return self.net(x, h, c, keep)
    return WithProbe


def _WithProbe(net):  # noqa: N802 - a class made on first use (torch is imported lazily)
    return _with_probe_class()(net)


def fmt_seconds(s):
    s = int(max(0, round(s)))
    return "%d:%02d:%02d" % (s // 3600, s // 60 % 60, s % 60) if s >= 3600 else "%d:%02d" % (s // 60, s % 60) if s >= 60 else "%ds" % s


class Trainer:
    """train::Trainer in PyTorch. rank / world: this process's place in a distributed run
    (torch.distributed initialised by the caller when world > 1)."""

    def __init__(self, ds, o, rank=0, world=1, device=None, init=None):
        import torch
        from .model import LstmDense, channel_weights
        self.torch = torch
        self.ds, self.o, self.rank, self.world = ds, o, rank, world
        self.device = torch.device(device or "cpu")
        self._validate()
        self.In, self.Out = ds.input_dim, ds.target_dim
        self.b0, self.b1 = emdata.rank_streams(o.batch, rank, world)
        self.net = LstmDense(self.In, o.hidden, self.Out)
        self.net.load_numpy(init if init is not None else random_lstm_dense(self.In, o.hidden, self.Out, o.seed))
        self.net.to(self.device)
        w = channel_weights(ds.target_joints, emdata.values_per_joint(ds.encoding), self.Out, ds.target_std,
                            o.root_weight, o.contact_weight, o.joint_weights, o.normalised_loss, len(ds.contact_targets))
        self.channel_weights = w
        self.w = torch.from_numpy(w.astype(np.float32)).to(self.device)
        # train::velocity_channel_weights: the rotation and root-height channels, not the contacts.
        if not (o.velocity_weight >= 0.0) or not np.isfinite(o.velocity_weight):
            raise ValueError("train::channel_weights: velocity_weight must be a finite number >= 0, found %g" % o.velocity_weight)
        u = o.velocity_weight * w
        if len(ds.contact_targets):
            u[len(u) - len(ds.contact_targets):] = 0.0
        self.u = torch.from_numpy(u.astype(np.float32)).to(self.device) if o.velocity_weight > 0 else None
        self.position = None
        if o.position_weight != 0.0 or o.position_velocity_weight != 0.0 or o.position_joints:  # checked even when off, as the C++ trainer does
            term = PositionTerm(torch, ds, o.position_weight, o.position_joints or DEFAULT_POSITION_JOINTS, self.device,
                                o.position_velocity_weight)
            self.position = term if term.on() else None
        self.train_takes = ds.split("train")
        self.dev_takes = ds.split("dev")
        if not self.train_takes:
            raise ValueError("train::Trainer: the dataset has no takes in the train split")
        self.train_frames = sum(t.frames for t in self.train_takes)
        self.model = self.net
        self.probe = None
        if world > 1:
            from torch.nn.parallel import DistributedDataParallel
            self.model = DistributedDataParallel(_WithProbe(self.net).to(self.device), gradient_as_bucket_view=True,
                                                 device_ids=[self.device.index] if self.device.type == "cuda" else None)
            self.probe = self.model.module.probe
        self.opt = torch.optim.Adam(self.net.parameters(), lr=o.lr, betas=(o.beta1, o.beta2), eps=o.eps, foreach=True)
        self.best = self.net.numpy_state()
        self.history = []
        self.epochs_done = self.step = self.best_epoch = self.since_best = 0
        self.best_dev = math.inf
        self.stopped = False
        self.on_step = None   # f(report dict) after every update (rank 0 and others alike)
        self.on_epoch = None  # f(epoch report dict)
        self.after_epoch = None

    def _validate(self):
        o, ds = self.o, self.ds

        def bad(what):
            raise ValueError("train::Trainer: " + what)
        if o.hidden <= 0:
            bad("hidden must be positive")
        if o.window <= 0:
            bad("window must be positive")
        if o.batch <= 0:
            bad("batch must be positive")
        if not (o.lr > 0.0) or not math.isfinite(o.lr):
            bad("learning rate must be a positive number, found %g" % o.lr)
        if not (o.clip >= 0.0):
            bad("clip norm must be >= 0")
        if o.packing not in emdata.PACKINGS:
            bad("packing: expected %s, found '%s'" % (" or ".join(emdata.PACKINGS), o.packing))
        if o.lr_schedule not in ("constant", "cosine", "exponential"):
            bad("lr schedule: expected constant, cosine or exponential, found '%s'" % o.lr_schedule)
        # The weight and the joints are PositionTerm's to check (constructed in __init__).
        if (o.position_weight != 0.0 or o.position_velocity_weight != 0.0 or o.position_joints) and ds.encoding != "expmap":
            bad("position_weight needs expmap outputs, the dataset's encoding is %s" % ds.encoding)
        if ds.frames == 0:
            bad("the dataset is empty")
        for name, v in (("input_std", ds.input_std), ("target_std", ds.target_std)):
            k = np.flatnonzero(~(v > 0))
            if k.size:
                bad("%s[%d] must be positive" % (name, k[0]))

    # ---- one window ----------------------------------------------------------------------------

    def _tensors(self, win):
        t = self.torch
        dev = self.device
        x = t.from_numpy(win.x).to(dev)
        tg = t.from_numpy(win.t).to(dev)
        m = t.from_numpy(win.mask).to(dev)
        keep = t.from_numpy((1 - win.resets).astype(np.float32)).to(dev).unsqueeze(-1)
        return x, tg, m, keep

    def _loss_sum(self, y, tg, m, keep):
        d = y - tg
        S = (m * (self.w * d * d).sum(-1)).sum()
        if self.u is not None:
            # TbpttEngine's velocity term: the residual's change between a stream's consecutive
            # frames in the window, where neither is padding and no sequence starts at the second.
            v = d[1:] - d[:-1]
            pair = m[1:] * m[:-1] * keep[1:, :, 0]
            S = S + (pair * (self.u * v * v).sum(-1)).sum()
        if self.position is not None:
            S = S + self.position(y, tg, m, keep[..., 0]).to(S.dtype)
        return S

    def _all_sum(self, values):
        t = self.torch
        v = t.tensor(values, dtype=t.float64, device=self.device)
        if self.world > 1:
            import torch.distributed as dist
            dist.all_reduce(v)
        return v.cpu().tolist()

    # ---- epochs --------------------------------------------------------------------------------

    def train(self):
        t, o = self.torch, self.o
        self.stopped = False
        run_start, frames_run = time.perf_counter(), 0
        params = list(self.net.parameters())
        while self.epochs_done < o.epochs and not (o.max_steps and self.step >= o.max_steps):
            epoch = self.epochs_done
            streams, steps, plan_frames = emdata.epoch_plan(self.train_takes, o.seed, epoch, o.batch, o.window, o.sequence_windows, o.packing)
            per_window = window_frames(streams, steps, o.window)
            wins = emdata.Windows(self.ds, streams, steps, o.window, self.b0, self.b1)
            B = self.b1 - self.b0
            h = t.zeros(B, o.hidden, device=self.device)
            c = t.zeros(B, o.hidden, device=self.device)
            t0 = time.perf_counter()
            ep_sum = ep_w = 0.0
            frames = n_steps = 0
            lr = 0.0
            self.net.train()
            for s in range(steps):
                if o.max_steps and self.step >= o.max_steps:
                    break
                win = wins.next_window()
                W = float(per_window[s])
                lr = learning_rate(o, self.step, epoch, (epoch + s / steps) / o.epochs)
                for g in self.opt.param_groups:
                    g["lr"] = lr
                x, tg, m, keep = self._tensors(win)
                y, h, c = self.model(x, h, c, keep)
                h, c = h.detach(), c.detach()
                S = self._loss_sum(y, tg, m, keep)
                # DDP averages the K processes' gradients: scale by K so the sum is the whole batch's.
                scale = self.world / W if W > 0 else 0.0
                loss = S * scale
                if self.probe is not None:
                    # The probe (value 0) gets the gradient S * K / W; DDP's average of it over the
                    # processes is the whole window's loss, all-reduced with the gradients (no extra sync).
                    loss = loss + self.probe * (S.detach() * scale)
                self.opt.zero_grad(set_to_none=False)
                if self.probe is not None and self.probe.grad is not None:
                    self.probe.grad.zero_()
                loss.backward()
                gn = float(t.nn.utils.clip_grad_norm_(params, o.clip if o.clip > 0 else float("inf")))
                ls = float(self.probe.grad) if self.probe is not None else (float(S.detach()) * scale)
                if not math.isfinite(ls) or not math.isfinite(gn):
                    raise ValueError("train::Trainer: the loss became %g at step %d (epoch %d); lower the learning rate (now %g) or clip norm"
                                     % (ls, self.step + 1, epoch + 1, lr))
                self.opt.step()
                self.step += 1
                n_steps += 1
                frames += int(W)
                frames_run += int(W)
                ep_sum += ls * W
                ep_w += W
                if self.on_step:
                    el, total = time.perf_counter() - t0, time.perf_counter() - run_start
                    left = (plan_frames - min(plan_frames, frames)) + (o.epochs - epoch - 1) * self.train_frames
                    self.on_step({"epoch": epoch, "epochs": o.epochs, "step": self.step, "step_in_epoch": s + 1,
                                  "steps_in_epoch": steps, "loss": ls, "epoch_loss": ep_sum / ep_w if ep_w else 0.0,
                                  "dev_loss": self.history[-1]["dev_loss"] if self.history else None, "lr": lr,
                                  "grad_norm": gn, "frames_per_second": frames / el if el > 0 else 0.0,
                                  "eta_seconds": total / frames_run * left if frames_run else 0.0})
            er = {"epoch": epoch, "train_loss": ep_sum / ep_w if ep_w else 0.0, "dev_loss": None, "lr": lr,
                  "seconds": 0.0, "frames": frames, "steps": n_steps, "best": False}
            if self.dev_takes:
                er["dev_loss"] = self.dev_loss()
                if not (self.best_dev < math.inf) or er["dev_loss"] < self.best_dev * (1.0 - o.min_delta):
                    self.best_dev = er["dev_loss"]
                    self.best_epoch = epoch
                    self.since_best = 0
                    self.best = self.net.numpy_state()
                    er["best"] = True
                else:
                    self.since_best += 1
            er["seconds"] = time.perf_counter() - t0
            self.history.append(er)
            self.epochs_done += 1
            if self.on_epoch:
                self.on_epoch(er)
            if o.patience > 0 and self.since_best >= o.patience:
                self.stopped = True
            if self.after_epoch:
                self.after_epoch(self)
            if self.stopped:
                break

    def evaluate(self, takes):
        """(loss sum, frames) of whole takes (stateful, forward only), over every process."""
        t, o = self.torch, self.o
        if not takes:
            return float("nan"), 1.0
        streams, steps = emdata.eval_plan(takes, o.batch, o.window)
        mine = [s for b, s in enumerate(streams) if b % self.world == self.rank]
        S = Wt = 0.0
        if mine:
            wins = emdata.Windows(self.ds, mine, steps, o.window)
            h = t.zeros(len(mine), o.hidden, device=self.device)
            c = t.zeros(len(mine), o.hidden, device=self.device)
            self.net.eval()
            with t.no_grad():
                for _ in range(steps):
                    win = wins.next_window()
                    x, tg, m, keep = self._tensors(win)
                    y, h, c = self.net(x, h, c, keep)
                    S += float(self._loss_sum(y, tg, m, keep))
                    Wt += float(win.frames)
            self.net.train()
        S, Wt = self._all_sum([S, Wt])
        return S, Wt

    def dev_loss(self):
        S, W = self.evaluate(self.dev_takes)
        return S / W if W > 0 else float("nan")

    def exports_best_epoch(self):
        """Whether best_state (and so the written model) is the best dev epoch's, not the last's."""
        return bool(self.o.keep_best and self.dev_takes and self.history)

    def best_state(self):
        if not self.exports_best_epoch():
            return self.net.numpy_state()
        return self.best

    # ---- checkpoints ---------------------------------------------------------------------------

    def save_checkpoint(self, path):
        t = self.torch
        state = {"format": "envmotion-torch-checkpoint", "version": 1, "input": self.In, "hidden": self.o.hidden,
                 "output": self.Out, "seed": self.o.seed, "epochs_done": self.epochs_done, "steps_done": self.step,
                 "best_dev": self.best_dev if math.isfinite(self.best_dev) else None, "best_epoch": self.best_epoch,
                 "since_best": self.since_best, "history": self.history, "dataset_frames": self.ds.frames,
                 "model": {k: v.detach().cpu() for k, v in self.net.state_dict().items()},
                 "optimizer": self.opt.state_dict(), "best": {k: t.from_numpy(v) for k, v in self.best.items()}}
        tmp = str(path) + ".tmp"
        t.save(state, tmp)
        os.replace(tmp, path)

    def load_checkpoint(self, path):
        t = self.torch
        try:
            st = t.load(path, map_location="cpu")
        except Exception as e:  # noqa: BLE001 - any unpickling failure is a bad file
            raise ValueError("%s: not a checkpoint of envmotion.train (%s)" % (path, e))
        if not isinstance(st, dict) or st.get("format") != "envmotion-torch-checkpoint":
            raise ValueError("%s: expected format 'envmotion-torch-checkpoint', found %r" % (path, st.get("format") if isinstance(st, dict) else type(st)))
        for k, mine in (("input", self.In), ("hidden", self.o.hidden), ("output", self.Out), ("dataset_frames", self.ds.frames)):
            if st.get(k) != mine:
                raise ValueError("%s: checkpoint field '%s' is %s, this run has %s" % (path, k, st.get(k), mine))
        self.net.load_state_dict(st["model"])
        self.net.to(self.device)
        self.opt.load_state_dict(st["optimizer"])
        self.best = {k: v.numpy().copy() for k, v in st["best"].items()}
        self.epochs_done, self.step = st["epochs_done"], st["steps_done"]
        self.best_epoch, self.since_best = st["best_epoch"], st["since_best"]
        self.best_dev = st["best_dev"] if st["best_dev"] is not None else math.inf
        self.history = list(st["history"])

    # ---- the model file ------------------------------------------------------------------------

    def metadata(self):
        """The metadata of train::Trainer::model_file: everything the C++ driver reads."""
        ds, o = self.ds, self.o
        input_joints = []
        n_pose = len(ds.input_names) - len(ds.locomotion_inputs)
        for n in ds.input_names[:n_pose]:
            if n.startswith("cell_"):
                continue
            cut = n.rfind("_r")
            joint = n if cut < 0 else n[:cut]
            if not input_joints or input_joints[-1] != joint:
                input_joints.append(joint)
        root_channel = self.Out - 1 - len(ds.contact_targets)
        f = lambda a: [float(v) for v in a]  # noqa: E731
        m = {"format": "envmotion-model", "rotation_encoding": ds.encoding, "input_joints": input_joints,
             "output_joints": list(ds.target_joints),
             "normalisation": {"input_mean": f(ds.input_mean), "input_std": f(ds.input_std),
                               "output_mean": f(ds.target_mean), "output_std": f(ds.target_std)},
             "sensor": ds.sensor if isinstance(ds.sensor, dict) else {},
             "producer": "envmotion.train (PyTorch)", "with_sensor": ds.with_sensor, "fps": ds.fps,
             "input_channels": list(ds.input_names), "output_channels": list(ds.target_names),
             "root_height_channel": root_channel}
        if ds.locomotion_inputs:
            m["locomotion_inputs"] = list(ds.locomotion_inputs)
        if len(ds.contact_targets) == 2:
            m["contact_channels"] = [root_channel + 1, root_channel + 2]
        m["target_parents"] = list(ds.target_parents)
        m["target_offsets"] = ds.target_offsets
        m["standing_head_top"] = ds.standing_head_top
        tr = {"seed": o.seed, "hidden": o.hidden, "epochs": self.epochs_done, "steps": self.step, "window": o.window,
              "batch": o.batch, "packing": o.packing, "processes": self.world, "lr": o.lr, "lr_schedule": o.lr_schedule, "clip_norm": o.clip,
              "root_height_weight": o.root_weight}
        if ds.contact_targets:
            tr["contact_weight"] = o.contact_weight
        if o.velocity_weight > 0:
            tr["velocity_weight"] = o.velocity_weight
        if o.position_weight > 0 or o.position_velocity_weight > 0:
            if o.position_weight > 0:
                tr["position_weight"] = o.position_weight
            if o.position_velocity_weight > 0:
                tr["position_velocity_weight"] = o.position_velocity_weight
            tr["position_joints"] = list(o.position_joints or DEFAULT_POSITION_JOINTS)
        best = self.exports_best_epoch()  # which epoch's parameters the file holds (the C++ trainer's fields)
        tr.update({"loss_units": "normalised" if o.normalised_loss else "encoding", "best_epoch": self.best_epoch,
                   "best_dev_loss": self.best_dev if math.isfinite(self.best_dev) else None,
                   "exported": "best_dev_epoch" if best else "last_epoch"})
        if self.history:
            tr["exported_epoch"] = self.best_epoch if best else self.history[-1]["epoch"]
        tr.update({"stopped_early": self.stopped, "train_frames": self.train_frames})
        if isinstance(self.ds.build, dict):  # the dataset's build options, as the C++ trainer records them
            tr["dataset"] = {k: v for k, v in self.ds.build.items() if k not in ("build_seconds", "notes", "shard")}
        tr["history"] = self.history
        m["training"] = tr
        return m

    def write_model(self, path, dtype="f32", self_test_steps=8):
        """The .emw: best (or last) weights, metadata, a self-test of torch's outputs on the
        inputs of io::make_self_test (tolerance 1e-4, as `envmotion train`)."""
        x = self_test_inputs(self.In, self_test_steps, self.o.seed)
        return emw.write_model(path, self.best_state(), dtype, self.metadata(), x, tolerance=1e-4)


# ---- command line ---------------------------------------------------------------------------------

def parser():
    ap = argparse.ArgumentParser(prog="python3 -m envmotion.train", description=__doc__.split("\n")[0],
                                 epilog="Defaults and meaning as `envmotion train` (docs/training.md, docs/python.md).")
    a = ap.add_argument
    a("--data", required=True, nargs="+",
      help=".emds dataset (envmotion dataset build), or its shards: several .emds files in order or the shard manifest "
           "(data.shards.json from --shard-frames N), read as one dataset")
    a("--out", required=True, help="model file (.emw)")
    a("--hidden", type=int, default=256)
    a("--epochs", type=int, default=10)
    a("--window", type=int, default=30)
    a("--batch", type=int, default=32, help="streams per update over all processes (a multiple of their number)")
    a("--seed", type=int, default=1)
    a("--lr", type=float, default=1e-3)
    a("--lr-schedule", choices=["cosine", "constant", "exponential"], default="cosine")
    a("--lr-final", type=float, default=0.1)
    a("--lr-gamma", type=float, default=0.9)
    a("--warmup", type=int, default=0)
    a("--clip", type=float, default=1.0)
    a("--patience", type=int, default=0)
    a("--min-delta", type=float, default=0.0)
    a("--sequence-windows", type=int, default=0)
    a("--packing", choices=list(emdata.PACKINGS), default=emdata.PACKINGS[0],
      help="how sequences fill the streams (least-loaded: the plan before stop 31)")
    a("--max-steps", type=int, default=0)
    a("--root-weight", type=float, default=1.0)
    a("--contact-weight", type=float, default=1.0)
    a("--velocity-weight", type=float, default=0.0)
    a("--position-weight", type=float, default=0.0)
    a("--position-velocity-weight", type=float, default=0.0)
    a("--position-joint", action="append", default=[], metavar="NAME")
    a("--joint-weight", action="append", default=[], metavar="NAME=W")
    a("--normalised-loss", action="store_true")
    a("--keep-last", action="store_true")
    a("--bf16", action="store_true")
    a("--resume", metavar="CKPT")
    a("--checkpoint", metavar="OUT.ckpt", help="default: OUT.ckpt (a torch.save file)")
    a("--init", metavar="M.emw", help="start from this model's weights instead of the seed's")
    a("--threads", type=int, default=0, help="torch / BLAS threads per process (default 1; more cores: more processes)")
    a("--device", default="auto", help="cpu, cuda or auto (cuda when available)")
    a("--progress", choices=["auto", "live", "plain", "none"], default="auto")
    a("--progress-interval", type=float, default=30.0, help="seconds between plain progress lines")
    a("--step-log", metavar="FILE.jsonl", help="one JSON line per update: step, epoch, loss, grad_norm, lr, frames_per_second (this epoch's so far)")
    return ap


def _positive(ap, name, v, lo=1):
    if v < lo:
        ap.error("--%s: expected a whole number >= %d, found %s" % (name, lo, v))


def limit_blas_threads(n):
    """Sets the thread count of an OpenBLAS that is already loaded (numpy loads the system BLAS when
    it is imported, and OpenBLAS reads OPENBLAS_NUM_THREADS only then: without this a "1 thread"
    process ran 2 OpenBLAS threads on a 2-core machine, and 2 DDP processes 4). Returns whether an
    OpenBLAS was found; other BLAS libraries are left alone."""
    import ctypes
    for name in ("libblas.so.3", "libopenblas.so.0"):
        try:
            lib = ctypes.CDLL(name, mode=os.RTLD_NOLOAD | os.RTLD_GLOBAL)
        except (OSError, AttributeError):
            continue
        setter = getattr(lib, "openblas_set_num_threads", None)
        if setter is not None:
            setter(int(n))
            return True
    return False


def main(argv=None):
    ap = parser()
    a = ap.parse_args(argv)
    for name in ("hidden", "epochs", "window", "batch"):
        _positive(ap, name, getattr(a, name))
    for name in ("seed", "warmup", "patience", "sequence_windows", "max_steps", "threads"):
        _positive(ap, name.replace("_", "-"), getattr(a, name), 0)
    jw = []
    for s in a.joint_weight:
        name, eq, w = s.partition("=")
        if not eq or not name:
            ap.error("--joint-weight: expected NAME=WEIGHT, found '%s'" % s)
        jw.append((name, float(w)))
    if a.position_joint and not a.position_weight > 0 and not a.position_velocity_weight > 0:
        ap.error("--position-joint: needs --position-weight W > 0 or --position-velocity-weight V > 0, found %g and %g"
                 % (a.position_weight, a.position_velocity_weight))
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    local_world = int(os.environ.get("LOCAL_WORLD_SIZE", str(world)))
    # Default 1: with OpenBLAS, 2 threads in one process ran at 1/17 of 1 thread's speed when the two
    # cores were shared with other work (docs/python.md); use more processes (torchrun) for more cores.
    threads = a.threads or 1
    # The BLAS torch calls (OpenBLAS, or whatever libblas.so.3 is) reads its thread count when it
    # is loaded: set it before importing torch, so K processes on K cores do not oversubscribe.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
    # numpy, imported with this module, has loaded that BLAS already and it sized its thread pool
    # then (one per core): tell it directly too.
    limit_blas_threads(threads)
    import torch
    import torch.distributed as dist
    dev = a.device
    if dev == "auto":
        dev = "cuda" if torch.cuda.is_available() else "cpu"
    if dev == "cuda":
        torch.cuda.set_device(local_rank)
        device = "cuda:%d" % local_rank
    else:
        device = "cpu"
    torch.set_num_threads(threads)
    if world > 1:
        dist.init_process_group("nccl" if dev == "cuda" else "gloo")
    o = Options(hidden=a.hidden, epochs=a.epochs, window=a.window, batch=a.batch, threads=threads, seed=a.seed, lr=a.lr,
                lr_schedule=a.lr_schedule, lr_final=a.lr_final, lr_gamma=a.lr_gamma, warmup=a.warmup, clip=a.clip,
                patience=a.patience, min_delta=a.min_delta, keep_best=not a.keep_last, sequence_windows=a.sequence_windows, packing=a.packing,
                max_steps=a.max_steps, root_weight=a.root_weight, contact_weight=a.contact_weight, velocity_weight=a.velocity_weight,
                position_weight=a.position_weight, position_velocity_weight=a.position_velocity_weight, position_joints=a.position_joint, joint_weights=jw,
                normalised_loss=a.normalised_loss, device=dev)
    try:
        # Every rank checks the header; only rank 0 scans the values (the C++ reader's finite check).
        ds = emdata.read_dataset(a.data[0] if len(a.data) == 1 else a.data, check_finite=(rank == 0))
        init = None
        if a.init:
            init, _, _, _ = emw.read_model(a.init)
        tr = Trainer(ds, o, rank, world, device, init)
        if a.resume:
            tr.load_checkpoint(a.resume)
    except (ValueError, OSError) as e:
        print("error: %s" % e, file=sys.stderr)
        if world > 1:
            dist.destroy_process_group()
        return 1
    checkpoint = a.checkpoint or a.out + ".ckpt"
    lead = rank == 0
    live = a.progress == "live" or (a.progress == "auto" and sys.stderr.isatty())
    slog = open(a.step_log, "w") if (a.step_log and lead) else None
    last_line = [0.0]

    def on_step(r):
        if slog:
            slog.write(json.dumps({k: r[k] for k in ("step", "epoch", "loss", "grad_norm", "lr", "frames_per_second")}) + "\n")
        if not lead or a.progress == "none":
            return
        now = time.perf_counter()
        if now - last_line[0] < (0.1 if live else a.progress_interval) and r["step_in_epoch"] != 1:
            return
        last_line[0] = now
        dev_s = "%.5g" % r["dev_loss"] if r["dev_loss"] is not None else "-"
        line = "epoch %d/%d  step %d/%d  loss %.5g  dev %s  %.0f frames/s  ETA %s" % (
            r["epoch"] + 1, r["epochs"], r["step_in_epoch"], r["steps_in_epoch"], r["loss"], dev_s,
            r["frames_per_second"], fmt_seconds(r["eta_seconds"]))
        sys.stderr.write(("\r\033[K" + line) if live else line + "\n")
        sys.stderr.flush()

    def on_epoch(e):
        if not lead or a.progress == "none":
            return
        dev_s = ("%.5g%s" % (e["dev_loss"], " (best)" if e["best"] else "")) if e["dev_loss"] is not None else "-"
        sys.stderr.write(("\r\033[K" if live else "") + "epoch %d/%d  train loss %.5g  dev %s  lr %.3g  %d steps  %.0f frames/s  %s\n" % (
            e["epoch"] + 1, o.epochs, e["train_loss"], dev_s, e["lr"], e["steps"], e["frames"] / e["seconds"] if e["seconds"] > 0 else 0,
            fmt_seconds(e["seconds"])))

    def after_epoch(t):
        if lead:
            t.save_checkpoint(checkpoint)

    tr.on_step, tr.on_epoch, tr.after_epoch = on_step, on_epoch, after_epoch
    if lead:
        sys.stderr.write("training %s: %d frames (%d train), in %d -> LSTM %d -> %d, window %d, batch %d, %d process%s x %d threads, %s, seed %d%s\n"
                         % (" ".join(a.data), ds.frames, tr.train_frames, ds.input_dim, o.hidden, ds.target_dim, o.window, o.batch, world,
                            "es" if world > 1 else "", threads, device, o.seed,
                            ", resumed after epoch %d" % tr.epochs_done if a.resume else ""))
    t0 = time.perf_counter()
    tr.train()
    seconds = time.perf_counter() - t0
    if slog:
        slog.close()
    status = 0
    if lead:
        nbytes = tr.write_model(a.out, "bf16" if a.bf16 else "f32")
        frames = sum(e["frames"] for e in tr.history)
        summary = {"model": a.out, "bytes": nbytes, "dtype": "bf16" if a.bf16 else "f32", "epochs": tr.epochs_done,
                   "steps": tr.step, "stopped_early": tr.stopped,
                   "final_train_loss": tr.history[-1]["train_loss"] if tr.history else 0.0,
                   "best_dev_loss": tr.best_dev if math.isfinite(tr.best_dev) else None, "seconds": seconds,
                   "train_frames_per_second": frames / seconds if seconds > 0 else 0.0, "processes": world,
                   "threads_per_process": threads, "device": device, "torch": torch.__version__, "checkpoint": checkpoint}
        print(json.dumps(summary, indent=2))
    if world > 1:
        dist.barrier()
        dist.destroy_process_group()
        # Leave without tearing DDP down: torch 1.13 can deadlock there. The trainer's
        # DistributedDataParallel holds the gloo process group; destroying it (when `tr` goes out of
        # scope) joins gloo's worker threads with the GIL held, and a worker that is still freeing a
        # tensor with a Python object waits for the GIL (seen in CI: one worker hung after writing
        # everything, main thread in ~ProcessGroupGloo -> std::thread::join, worker in
        # TensorImpl::destroy_pyobj_if_needed -> PyEval_AcquireThread). All output is written and
        # both ranks have passed the barrier.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


if __name__ == "__main__":
    sys.exit(main())
