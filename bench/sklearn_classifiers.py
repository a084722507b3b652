#!/usr/bin/env python3
"""scikit-learn side of `cargo bench -p proprio-models --bench classifiers`.

Reads the windows the Rust bench dumped (f32 / int32 little-endian, shapes in shape.json),
fits RandomForestClassifier(n_estimators=100, n_jobs=-1, random_state=0) on the training
windows and SVC(C=1, gamma="scale", probability=True) on the SVM subsample, times fit and
predict_proba on the test windows the same way as the Rust side (wall clock, data already in
memory; CPU time of all threads too), and prints one line per model:
`model fit_s fit_cpu_s predict_s predict_cpu_s accuracy`.

Usage: python3 bench/sklearn_classifiers.py DIR
"""
import json
import os
import sys
import time

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.svm import SVC


def main(d):
    with open(os.path.join(d, "shape.json")) as f:
        s = json.load(f)
    nf = s["n_features"]
    x_train = np.fromfile(os.path.join(d, "x_train.f32"), dtype="<f4").reshape(s["n_train"], nf)
    y_train = np.fromfile(os.path.join(d, "y_train.i32"), dtype="<i4")
    x_test = np.fromfile(os.path.join(d, "x_test.f32"), dtype="<f4").reshape(s["n_test"], nf)
    y_test = np.fromfile(os.path.join(d, "y_test.i32"), dtype="<i4")
    svm_idx = np.fromfile(os.path.join(d, "svm_idx.i32"), dtype="<i4")
    assert len(svm_idx) == s["n_svm"]

    models = [
        ("rf", RandomForestClassifier(n_estimators=100, n_jobs=-1, random_state=0), x_train, y_train),
        ("svm", SVC(C=1.0, gamma="scale", probability=True, random_state=0),
         x_train[svm_idx], y_train[svm_idx]),
    ]
    if os.environ.get("PROPRIO_SKLEARN_ONLY"):
        models = [m for m in models if m[0] == os.environ["PROPRIO_SKLEARN_ONLY"]]
    for name, model, x, y in models:
        t, c = time.perf_counter(), time.process_time()
        model.fit(x, y)
        fit_s, fit_cpu = time.perf_counter() - t, time.process_time() - c
        t, c = time.perf_counter(), time.process_time()
        p = model.predict_proba(x_test)
        predict_s, predict_cpu = time.perf_counter() - t, time.process_time() - c
        acc = float(np.mean(model.classes_[p.argmax(axis=1)] == y_test))
        print(f"{name} {fit_s:.4f} {fit_cpu:.4f} {predict_s:.4f} {predict_cpu:.4f} {acc:.6f}",
              flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
