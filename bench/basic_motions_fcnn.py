#!/usr/bin/env python3
"""The paper's FC-NN in PyTorch on UEA BasicMotions, with and without augmentation.

The cross-check of crates/neural/README.md "BasicMotions acceptance": flattened window of
the whole series (100 x 6, channels standardised with the training statistics) -> 128 -> 64
(ReLU, dropout 0.1) -> 4, Glorot-uniform kernels, Adam 1e-3 (eps 1e-7), batch 32, L1 1e-4 on
every kernel, all 40 training series, test accuracy per seed.

    python3 bench/basic_motions_fcnn.py none 5 100     # augmentation, seeds, epochs
    python3 bench/basic_motions_fcnn.py delay 5 100    # proprio's default for the FC-NN
    python3 bench/basic_motions_fcnn.py rotate 5 100   # circular shift per window
"""
import sys
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

DATA = Path(__file__).resolve().parent.parent.parent / "shared/data/uea/BasicMotions"


def read_ts(path):
    xs, ys, data = [], [], False
    for line in open(path):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if not data:
            data = line.lower() == "@data"
            continue
        *dims, label = line.split(":")
        xs.append(np.array([[float(v) for v in d.split(",")] for d in dims]).T)
        ys.append(label)
    return np.array(xs, dtype=np.float32), ys


def augment(xb, mode, rng):
    if mode == "none":
        return xb
    x = xb.numpy().copy()
    w = x.shape[1]
    for j in range(len(x)):
        if mode == "delay":  # x'[t] = x[max(t - k, 0)], k in 0..=w/2
            k = rng.integers(0, w // 2 + 1)
            x[j] = xb.numpy()[j, np.maximum(np.arange(w) - k, 0)]
        elif mode == "rotate":  # x'[t] = x[(t + k) mod w]
            x[j] = np.roll(xb.numpy()[j], -rng.integers(0, w), 0)
        else:
            raise SystemExit(f"unknown augmentation {mode}")
    return torch.tensor(x)


def main():
    mode = sys.argv[1] if len(sys.argv) > 1 else "none"
    seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    epochs = int(sys.argv[3]) if len(sys.argv) > 3 else 100
    torch.set_num_threads(2)
    xtr, ytr = read_ts(DATA / "BasicMotions_TRAIN.ts")
    xte, yte = read_ts(DATA / "BasicMotions_TEST.ts")
    classes = sorted(set(ytr))
    ytr = torch.tensor([classes.index(v) for v in ytr])
    yte = np.array([classes.index(v) for v in yte])
    mean, sd = xtr.reshape(-1, 6).mean(0), xtr.reshape(-1, 6).std(0)
    xtr, xte = torch.tensor((xtr - mean) / sd), torch.tensor((xte - mean) / sd)
    accs = []
    for seed in range(seeds):
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        net = nn.Sequential(nn.Flatten(), nn.Linear(600, 128), nn.ReLU(), nn.Dropout(0.1),
                            nn.Linear(128, 64), nn.ReLU(), nn.Dropout(0.1), nn.Linear(64, 4))
        dense = [m for m in net if isinstance(m, nn.Linear)]
        for m in dense:
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
        opt = torch.optim.Adam(net.parameters(), lr=1e-3, eps=1e-7)
        for _ in range(epochs):
            net.train()
            perm = torch.randperm(len(xtr))
            for i in range(0, len(xtr), 32):
                idx = perm[i:i + 32]
                loss = nn.functional.cross_entropy(net(augment(xtr[idx], mode, rng)), ytr[idx])
                loss = loss + 1e-4 * sum(m.weight.abs().sum() for m in dense)
                opt.zero_grad()
                loss.backward()
                opt.step()
        net.eval()
        with torch.no_grad():
            accs.append(float((net(xte).argmax(1).numpy() == yte).mean()))
    print(f"{mode}: test accuracy per seed {[round(a, 3) for a in accs]}, mean {np.mean(accs):.3f}")


if __name__ == "__main__":
    main()
