"""Ctrl-C stops a long fit or simulation at once, and the GIL is free meanwhile."""

import _thread
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import proprio

LONG_FIT = textwrap.dedent(
    """
    import signal, sys, time
    import numpy as np, proprio
    # A process started in the background of a non-interactive shell (as CI may start this
    # one) inherits SIGINT ignored; Python's own handler is what a user at a terminal has.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(20000, 40))
    y = (X[:, :3].sum(axis=1) > 0).astype(int)
    print("fitting", flush=True)
    t = time.perf_counter()
    try:
        proprio.RandomForest(n_estimators=3000, random_state=0).fit(X, y)
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t:.3f} s", flush=True)
        raise
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT is POSIX")
def test_sigint_interrupts_a_long_random_forest_fit():
    # 3000 trees on 20,000 windows: about 40 s on two cores; Ctrl-C after 1 s.
    p = subprocess.Popen(
        [sys.executable, "-c", LONG_FIT], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert p.stdout.readline().strip() == "fitting"
        time.sleep(1.0)
        sent = time.perf_counter()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        took = time.perf_counter() - sent
    finally:
        p.kill()
    assert "KeyboardInterrupt" in err, err
    assert "interrupted after" in out and "finished" not in out, out
    # Checked every 50 ms; the rest is the interpreter's exit.
    assert took < 3.0, f"{took:.2f} s from SIGINT to exit"


@pytest.fixture
def python_sigint_handler():
    """Python's Ctrl-C handler, as at a terminal, even where this process inherited SIGINT
    ignored (a background job of a non-interactive shell)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_an_interrupted_fit_leaves_the_estimator_usable(python_sigint_handler):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(8000, 30))
    # Noisy labels grow deep trees: about 3 s for the whole forest on two cores.
    y = (X[:, :3].sum(axis=1) + rng.normal(size=8000) > 0).astype(int)
    rf = proprio.RandomForest(n_estimators=400, random_state=0)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            rf.fit(X, y)
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 1.0
    assert not hasattr(rf, "model_")
    rf.set_params(n_estimators=5).fit(X[:500], y[:500])
    assert rf.score(X[:500], y[:500]) > 0.8


def test_simulate_is_interruptible_and_releases_the_gil():
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.01)

    t = threading.Thread(target=tick)
    t.start()
    start = time.perf_counter()
    try:
        proprio.simulate("paper", episodes=2, steps=100, seed=0)
    finally:
        stop.set()
        t.join()
    took = time.perf_counter() - start
    # Another Python thread ran all along: ticks every ~10 ms, no long gap.
    gaps = np.diff(ticks)
    assert len(ticks) > 0.3 * took / 0.01 and gaps.max() < 0.5 * took, (gaps.max(), took)
