#!/usr/bin/env python3
"""The paper's FC-NN, LSTM and TCN in PyTorch, timed like proprio-neural's bench.

Same architectures as crates/neural (see its README): windows 100 x 4, 8 classes,
Adam, dropout, L1 penalty added to the class-weighted cross-entropy, time-shift
augmentation, the TCN run on its receptive field (29 steps).
Training throughput (windows/s, default torch threads) and single-window inference
latency (batch 1, torch.set_num_threads(1), median).

    python3 bench/pytorch_networks.py            # table
    python3 bench/pytorch_networks.py --json     # one JSON object per network (read by the Rust bench)
    python3 bench/pytorch_networks.py --device cuda   # on the GPU (bench/gpu.sh)
"""
import argparse
import json
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

W, C, M = 100, 4, 8


class Fcnn(nn.Module):
    def __init__(self, layers=(128, 64), p=0.1):
        super().__init__()
        dims = [W * C, *layers]
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims, dims[1:]))
        self.head = nn.Linear(dims[-1], M)
        self.p = p
        self.l1, self.l1_all = 1e-4, True

    def forward(self, x):
        h = x.flatten(1)
        for l in self.hidden:
            h = F.dropout(F.relu(l(h)), self.p, self.training)
        return self.head(h)

    def penalty(self):
        ws = [self.head.weight] + ([l.weight for l in self.hidden] if self.l1_all else [])
        return sum(w.abs().sum() for w in ws)


class Lstm(nn.Module):
    def __init__(self, layers=(128, 64, 32), p=0.05):
        super().__init__()
        dims = [C, *layers]
        self.layers = nn.ModuleList(nn.LSTM(a, b, batch_first=True) for a, b in zip(dims, dims[1:]))
        self.head = nn.Linear(dims[-1], M)
        self.p = p
        self.l1 = 1e-2

    def forward(self, x):
        h = x
        for l in self.layers:
            if self.training and self.p > 0:  # one mask per sequence, as in crates/neural
                mask = torch.bernoulli(torch.full((h.shape[0], 1, h.shape[2]), 1 - self.p, device=h.device)) / (1 - self.p)
                h = h * mask
            h, _ = l(h)
        return self.head(h[:, -1])

    def penalty(self):
        return self.head.weight.abs().sum()


class CausalConv(nn.Conv1d):
    def __init__(self, a, b, k, d):
        super().__init__(a, b, k, dilation=d)
        self.pad = (k - 1) * d

    def forward(self, x):
        return super().forward(F.pad(x, (self.pad, 0)))


class Block(nn.Module):
    def __init__(self, a, f, k, d, p):
        super().__init__()
        self.c1, self.c2 = CausalConv(a, f, k, d), CausalConv(f, f, k, d)
        self.short = nn.Conv1d(a, f, 1) if a != f else None
        self.p = p

    def forward(self, x):
        y = F.dropout1d(F.relu(self.c1(x)), self.p, self.training)
        y = F.dropout1d(F.relu(self.c2(y)), self.p, self.training)
        return F.relu(y + (self.short(x) if self.short is not None else x))


class Tcn(nn.Module):
    def __init__(self, filters=(256, 256, 128), dilations=(1, 2, 4), k=3, p=0.1):
        super().__init__()
        dims = [C, *filters]
        self.blocks = nn.Sequential(*(Block(a, f, k, d, p) for a, f, d in zip(dims, dims[1:], dilations)))
        self.head = nn.Linear(dims[-1], M)
        self.l1 = 1e-3
        # Steps the last output depends on: 1 + 2 (k - 1) sum(d) = 29 for the paper's TCN.
        self.receptive_field = 1 + 2 * (k - 1) * sum(dilations)

    def forward(self, x):
        # Like crates/neural: only the last step is classified, so only the last
        # receptive_field steps are run (the same logits as the whole window).
        x = x[:, -self.receptive_field:]
        return self.head(self.blocks(x.transpose(1, 2))[:, :, -1])

    def penalty(self):
        return self.head.weight.abs().sum()


NETS = {"fcnn": (Fcnn, 1e-3), "lstm": (Lstm, 1e-3), "tcn": (Tcn, 1e-4)}


def sync(device):
    # CUDA runs asynchronously: a timer must wait for the queued work.
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench(name, n, epochs, batch, reps, device=torch.device("cpu")):
    torch.manual_seed(1)
    cls, lr = NETS[name]
    model = cls().to(device)
    x = (torch.rand(n, W, C) * 2 - 1).to(device)
    y = (torch.arange(n) % M).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=lr, eps=1e-7)

    def epoch():
        model.train()
        perm = torch.randperm(n, device=device)
        for i in range(0, n, batch):
            idx = perm[i:i + batch]
            # Time-shift augmentation, as crates/neural's default: each window rotated in
            # time by its own random number of steps.
            k = torch.randint(0, W, (len(idx), 1), device=device)
            xb = x[idx[:, None], (torch.arange(W, device=device)[None, :] + k) % W]
            opt.zero_grad()
            loss = F.cross_entropy(model(xb), y[idx]) + model.l1 * model.penalty()
            loss.backward()
            opt.step()

    epoch()  # warm-up
    sync(device)
    t0 = time.perf_counter()
    for _ in range(epochs):
        epoch()
    sync(device)
    train_wps = epochs * n / (time.perf_counter() - t0)

    model.eval()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    one = x[:1]
    with torch.inference_mode():
        for _ in range(10):
            F.softmax(model(one), 1)
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            F.softmax(model(one), 1).tolist()
            ts.append((time.perf_counter() - t0) * 1e3)
    torch.set_num_threads(threads)
    ts.sort()
    return train_wps, ts[len(ts) // 2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--windows", type=int, default=256)
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--only", choices=list(NETS), action="append")
    ap.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N")
    a = ap.parse_args()
    device = torch.device(a.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"--device {a.device}: this torch {torch.__version__} sees no CUDA device")
    if not a.json:
        name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
        print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {a.device} ({name})")
        print("| network | train (windows/s) | latency (ms) |")
        print("|---|---:|---:|")
    for name in a.only or NETS:
        wps, lat = bench(name, a.windows, a.epochs, a.batch, a.reps, device)
        if a.json:
            print(json.dumps({"network": name, "train_wps": wps, "latency_ms": lat}), flush=True)
        else:
            print(f"| {name} | {wps:.0f} | {lat:.3f} |", flush=True)


if __name__ == "__main__":
    main()
