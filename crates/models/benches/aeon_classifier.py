#!/usr/bin/env python3
"""aeon side of `cargo bench -p proprio-models --bench multirocket_hydra` and `--bench ucr`.

Reads the windows a Rust bench dumped (f32 / int32 little-endian, `[window][step][channel]`,
shapes in shape.json), fits one of aeon's classifiers with n_jobs = the bench's threads,
predicts the test windows, and prints one line:
`aeon fit_s fit_cpu_s predict_s predict_cpu_s accuracy` (wall clock and CPU time of all
threads, data already in memory). Before timing, a fit on a few windows compiles aeon's numba
functions (or loads them from numba's cache) and loads torch; its time goes to stderr.

    python3 crates/models/benches/aeon_classifier.py DIR MODEL

MODEL: `minirocket` (MiniRocketClassifier, n_kernels from shape.json's n_features) or
`multirocket-hydra` (MultiRocketHydraClassifier, aeon's defaults). Needs
`pip install aeon==1.6.0 torch==2.15.0`.
"""
import json
import os
import sys
import time


def main(d, kind):
    with open(os.path.join(d, "shape.json")) as f:
        s = json.load(f)
    threads = s["threads"]
    # BLAS threads as the Rust side's (set before numpy loads its BLAS).
    for var in ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"]:
        os.environ.setdefault(var, str(threads))
    import numpy as np

    w, c = s["w"], s["c"]

    # aeon reads (n_cases, n_channels, n_timepoints).
    def load(name, n):
        x = np.fromfile(os.path.join(d, name), dtype="<f4").reshape(n, w, c)
        return np.ascontiguousarray(x.transpose(0, 2, 1))

    x_train = load("x_train.f32", s["n_train"])
    x_test = load("x_test.f32", s["n_test"])
    y_train = np.fromfile(os.path.join(d, "y_train.i32"), dtype="<i4")
    y_test = np.fromfile(os.path.join(d, "y_test.i32"), dtype="<i4")
    seed = s.get("seed", 0)

    t = time.perf_counter()
    if kind == "minirocket":
        from aeon.classification.convolution_based import MiniRocketClassifier

        def make():
            return MiniRocketClassifier(
                n_kernels=s.get("n_features", 10_000), n_jobs=threads, random_state=seed
            )

    elif kind == "multirocket-hydra":
        import torch  # noqa: F401  (loaded before timing, as numba's compile)
        from aeon.classification.convolution_based import MultiRocketHydraClassifier

        def make():
            return MultiRocketHydraClassifier(n_jobs=threads, random_state=seed)

    else:
        sys.exit(f"unknown model {kind}")

    idx = np.concatenate([np.flatnonzero(y_train == k)[:5] for k in np.unique(y_train)])
    make().fit(x_train[idx], y_train[idx]).predict(x_test[:5])
    print(f"aeon {kind}: import and numba compile/cache load {time.perf_counter() - t:.1f} s",
          file=sys.stderr)

    model = make()
    t, cpu = time.perf_counter(), time.process_time()
    model.fit(x_train, y_train)
    fit_s, fit_cpu = time.perf_counter() - t, time.process_time() - cpu
    t, cpu = time.perf_counter(), time.process_time()
    pred = model.predict(x_test)
    predict_s, predict_cpu = time.perf_counter() - t, time.process_time() - cpu
    acc = float(np.mean(pred == y_test))
    ridge = getattr(model, "estimator_", None) or getattr(model, "classifier", None)
    if ridge is not None and hasattr(ridge, "alpha_"):
        print(f"aeon {kind}: alpha {ridge.alpha_:.4g}", file=sys.stderr)
    print(f"aeon {fit_s:.4f} {fit_cpu:.4f} {predict_s:.4f} {predict_cpu:.4f} {acc:.6f}",
          flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
