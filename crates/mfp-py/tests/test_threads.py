"""One model shared by many Python threads: identical results, and the GIL is released."""

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import mfp
from conftest import SMALL, make_futures, make_histories


def test_concurrent_calls_give_identical_results(model):
    scenes = [make_histories(n, model.hist_steps, seed=n) for n in (1, 3, 5, 8, 16)]
    serial = [model.predict(h) for h in scenes]

    def work(i):
        h = scenes[i % len(scenes)]
        p = model.predict(h)
        fut = make_futures(h, model.fut_steps)
        return i, p.means, p.covs, p.mode_probs, p.sample(20, seed=i), model.log_likelihood(h, fut)

    with ThreadPoolExecutor(max_workers=8) as pool:
        results = list(pool.map(work, range(64)))
    for i, means, covs, probs, samples, ll in results:
        ref = serial[i % len(scenes)]
        np.testing.assert_array_equal(means, ref.means)
        np.testing.assert_array_equal(covs, ref.covs)
        np.testing.assert_array_equal(probs, ref.mode_probs)
        np.testing.assert_array_equal(samples, ref.sample(20, seed=i))
        h = scenes[i % len(scenes)]
        np.testing.assert_array_equal(ll, model.log_likelihood(h, make_futures(h, model.fut_steps)))


def test_concurrent_predict_many(model):
    scenes = [make_histories(6, model.hist_steps, seed=s) for s in range(10)]
    ref = [p.means for p in model.predict_many(scenes)]
    with ThreadPoolExecutor(max_workers=4) as pool:
        outs = list(pool.map(lambda _: [p.means for p in model.predict_many(scenes)], range(8)))
    for out in outs:
        for a, b in zip(out, ref):
            np.testing.assert_array_equal(a, b)


def test_gil_is_released_during_computation():
    """While one long native call runs in a thread, the main thread keeps running Python code."""
    big = mfp.Model.random({"modes": 3}, seed=0)  # reference sizes: slow enough to observe
    scene = make_histories(16, big.hist_steps, seed=0)
    start = time.perf_counter()
    big.predict_many([scene] * 2)
    per_scene = (time.perf_counter() - start) / 2
    scenes = [scene] * max(2, int(np.ceil(0.5 / max(per_scene, 1e-4))))  # one call of ~0.5 s

    done = threading.Event()
    span = {}

    def worker():
        t0 = time.perf_counter()
        big.predict_many(scenes)
        span["t"] = time.perf_counter() - t0
        done.set()

    th = threading.Thread(target=worker)
    stamps = [time.perf_counter()]
    th.start()
    while not done.is_set():
        time.sleep(0.001)
        stamps.append(time.perf_counter())
    th.join()
    # Holding the GIL, the call would stall the main thread for its whole duration.
    gaps = np.diff(stamps)
    assert gaps.max() < 0.5 * span["t"], (gaps.max(), span["t"], len(stamps))
    assert len(stamps) > 10


def test_thread_count_changes_no_bit(model, hist):
    pooled = model.predict(hist)
    alone = model.predict(hist, threads=1)
    assert np.array_equal(pooled.means, alone.means)
    assert np.array_equal(pooled.covs, alone.covs)
    assert np.array_equal(model.predict(hist, threads=0).mode_probs, alone.mode_probs)
    # Issue 15: any count is a pool of that many threads (it used to be refused).
    assert np.array_equal(model.predict(hist, threads=2).means, alone.means)
    with pytest.raises(ValueError, match="threads"):
        model.predict(hist, threads=-2)


@pytest.mark.parametrize("rollout", ["interactive", "independent"])
def test_any_thread_count_gives_the_same_bits(model, rollout):
    """Pools of 2 and 3 threads split the agents into different row blocks (24 agents: 12 + 12
    rows vs 8 + 8 + 8; 33: 20 + 13 vs 12 + 12 + 9) run on different threads; every bit stays."""
    for n in (1, 5, 16, 24, 33):
        hist = make_histories(n, model.hist_steps, seed=n)
        ref = model.predict(hist, rollout=rollout, threads=1)
        for threads in (2, 3, 0, None, 2):
            p = model.predict(hist, rollout=rollout, threads=threads)
            assert np.array_equal(p.means, ref.means), (n, threads)
            assert np.array_equal(p.covs, ref.covs), (n, threads)
            assert np.array_equal(p.mode_probs, ref.mode_probs), (n, threads)


def test_pooled_calls_from_many_python_threads(model):
    """Concurrent calls sharing one pool of 2 (and one of 3) threads: each gets its own numbers."""
    scenes = [make_histories(n, model.hist_steps, seed=n) for n in (3, 9, 16, 24)]
    ref = [model.predict(h, threads=1).means for h in scenes]

    def work(i):
        return i, model.predict(scenes[i % len(scenes)], threads=2 + i % 2).means

    with ThreadPoolExecutor(max_workers=6) as pool:
        for i, means in pool.map(work, range(48)):
            np.testing.assert_array_equal(means, ref[i % len(scenes)])


def test_thread_counts_out_of_range_are_refused(model, hist):
    for bad in (-1, 1025, 2**40):
        with pytest.raises(ValueError, match=r"threads: .*got -?\d+"):
            model.predict(hist, threads=bad)


def test_bench_core_times_the_core(model, hist):
    """The bench helper of benches/binding_vs_rust.py: one time per rep, on any thread count."""
    from mfp._mfp import _bench_core

    for threads in (0, 1, 2):
        times = _bench_core(model, hist, threads, reps=3)
        assert len(times) == 3 and all(t > 0 for t in times)
    with pytest.raises(ValueError, match="histories"):
        _bench_core(model, hist[:, :2], 1)
