"""What the Python package adds to a Baum-Welch iteration over the C++ engine.

The same data (240 sequences × 180 frames, d = 14) and initial model
(N = 24, full covariances), maximum likelihood on both sides: per-iteration
seconds of `avmap hmm fit` (the engine's E- and M-step) against
`avmap.hmm.GaussianHMM.fit` (the engine's E-step and statistics through the
binding, hmmlearn's M-step in NumPy), on the same threads. C++: the median
of iterations 2..n; Python: (fit of n iterations − fit of 1) / (n − 1);
medians over the repetitions, the two interleaved, and the ratio of the
fastest repetitions beside it (this machine is shared: the minimum is the
least disturbed).

Usage: PYTHONPATH=build/python python3 bench/python/overhead.py build/apps/avmap [--threads T] [--repetitions R]
"""
import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from avmap import hmm


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("avmap")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repetitions", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=6)
    parser.add_argument("--states", type=int, default=24)
    parser.add_argument("--dim", type=int, default=14)
    a = parser.parse_args()
    rng = np.random.default_rng(3)
    centres = rng.normal(scale=3.0, size=(a.states, a.dim))
    x = centres[rng.integers(0, a.states, size=240 * 180 // 30).repeat(30)] + rng.normal(size=(240 * 180, a.dim))
    lengths = [180] * 240
    work = Path(tempfile.mkdtemp())
    init = hmm.GaussianHMM(n_components=a.states, covariance_type="full", n_iter=0, random_state=1).fit(x, lengths)
    init.save(work / "init.npz")
    np.savez(work / "data.npz", X=x, lengths=np.array(lengths))
    cli, py = [], []
    for _ in range(a.repetitions):
        out = subprocess.run([a.avmap, "--json", "hmm", "fit", "--data", str(work / "data.npz"), "--init", str(work / "init.npz"),
                              "--iterations", str(a.iterations), "--tol", "0", "--variance-floor", "0", "--posterior-threshold", "0",
                              "--threads", str(a.threads), "-o", str(work / "cli.npz")], capture_output=True, text=True, check=True)
        seconds = [json.loads(l)["seconds"] for l in out.stdout.splitlines() if '"iteration"' in l]
        cli.append(statistics.median(seconds[1:]))  # the engine's own timing of each iteration
        # Per iteration inside one fit: (fit of n iterations − fit of 1) / (n − 1), from the same start.
        def fit_seconds(n):
            model = hmm.load(work / "init.npz", n_iter=n, tol=-np.inf, covars_prior=0.0, covars_weight=1.0, n_threads=a.threads)
            start = time.perf_counter()
            model.fit(x, lengths)
            return time.perf_counter() - start
        one = fit_seconds(1)
        py.append((fit_seconds(a.iterations) - one) / (a.iterations - 1))
    c, p = statistics.median(cli), statistics.median(py)
    print(f"d={a.dim} N={a.states} full, {len(x)} frames, {a.threads} thread(s), {a.repetitions} repetitions:")
    print(f"  C++ `avmap hmm fit`      {1e3 * c:8.2f} ms per iteration (median)")
    print(f"  Python GaussianHMM.fit   {1e3 * p:8.2f} ms per iteration (median)")
    print(f"  Python / C++             {p / c:8.3f} (medians), {min(py) / min(cli):.3f} (fastest repetitions)")


main()
