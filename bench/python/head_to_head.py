"""avmap.hmm against hmmlearn 0.3.3 and pomegranate 0.14.8 (Debian): the same data and the same initial model,
Baum-Welch for a few iterations, seconds per iteration and the log-likelihoods each reaches.

Data: 240 sequences × 180 frames (43,200 frames, the Table II size) from 12 clusters in d = 14, 40 or 154
dimensions; model: N = 24 states, full covariances, a uniform chain, means at 24 frames and every covariance
the data's. avmap.hmm.GaussianHMM with n_threads=1 and with all cores (its M-step is hmmlearn's, priors and
all); hmmlearn's GaussianHMM (NumPy's BLAS limited to one thread, and left to its default); pomegranate's
HiddenMarkovModel.from_matrix with MultivariateGaussianDistribution states, fit(algorithm="baum-welch") with
n_jobs=1 and all cores. Each configuration runs in its own process (thread counts are fixed when NumPy
loads). hmmlearn and pomegranate are optional (a configuration whose library is missing is left out).

Usage: PYTHONPATH=build/python /usr/bin/python3 bench/python/head_to_head.py [--dims 14,40,154] [-o runs.jsonl]
"""
import argparse
import json
import os
import subprocess
import sys
import time

PEER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "peers", "hmmlearn-0.3.3")


def problem(d):
    import numpy as np
    rng = np.random.default_rng(d)
    centres = rng.normal(scale=2.0, size=(12, d))
    states = rng.integers(0, 12, size=43200 // 30).repeat(30)
    X = centres[states] + rng.normal(size=(43200, d))
    N = 24
    return X, [180] * 240, np.full(N, 1 / N), np.full((N, N), 1 / N), X[rng.choice(43200, N, replace=False)].copy(), np.tile(np.cov(X.T), (N, 1, 1))


def run_one(library, threads, d, iterations):
    """One configuration: JSON with seconds per iteration and the log-likelihood after `iterations`."""
    import numpy as np
    X, lengths, start, trans, means, covs = problem(d)
    if library == "avmap":
        from avmap import hmm
        m = hmm.GaussianHMM(24, "full", init_params="", n_iter=iterations, tol=-np.inf, n_threads=threads)
        m.startprob_, m.transmat_, m.means_, m.covars_ = start, trans, means, covs
        began = time.perf_counter()
        m.fit(X, lengths)
        seconds = time.perf_counter() - began
        final, trace = m.score(X, lengths), list(m.monitor_.history)
    elif library == "hmmlearn":
        sys.path.insert(0, PEER)
        from hmmlearn import hmm
        m = hmm.GaussianHMM(24, "full", init_params="", n_iter=iterations, tol=-np.inf)
        m.startprob_, m.transmat_, m.means_, m.covars_ = start, trans, means, covs
        began = time.perf_counter()
        m.fit(X, lengths)
        seconds = time.perf_counter() - began
        final, trace = m.score(X, lengths), list(m.monitor_.history)
    else:
        from pomegranate import HiddenMarkovModel, MultivariateGaussianDistribution
        dists = [MultivariateGaussianDistribution(means[j].copy(), covs[j].copy()) for j in range(24)]
        m = HiddenMarkovModel.from_matrix(trans.copy(), dists, start.copy())
        sequences = [X[i * 180:(i + 1) * 180] for i in range(240)]
        began = time.perf_counter()
        m.fit(sequences, algorithm="baum-welch", max_iterations=iterations, min_iterations=iterations, stop_threshold=1e-300,
              n_jobs=threads if threads > 0 else os.cpu_count())
        seconds = time.perf_counter() - began
        final, trace = float(sum(m.log_probability(s) for s in sequences)), []
    return {"library": library, "threads": threads, "d": d, "iterations": iterations, "seconds_per_iteration": seconds / iterations,
            "final_log_likelihood": float(final), "trace": [float(v) for v in trace]}


def available(library):
    probe = {"avmap": "import avmap", "hmmlearn": f"import sys; sys.path.insert(0, {PEER!r}); import hmmlearn, sklearn",
             "pomegranate": "import pomegranate"}[library]
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--dims", default="14,40,154")
    parser.add_argument("-o", "--output", default="-")
    parser.add_argument("--one", nargs=4, metavar=("LIBRARY", "THREADS", "D", "ITERATIONS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        library, threads, d, iterations = args.one
        print(json.dumps(run_one(library, int(threads), int(d), int(iterations))))
        return
    cores = os.cpu_count()
    out = sys.stdout if args.output == "-" else open(args.output, "w")
    for d in (int(x) for x in args.dims.split(",")):
        iterations = 2 if d > 100 else 4
        for library, threads, blas in (("avmap", 1, "1"), ("avmap", 0, "1"), ("hmmlearn", 1, "1"), ("hmmlearn", 0, None),
                                       ("pomegranate", 1, "1"), ("pomegranate", 0, None)):
            if not available(library):
                print(f"head_to_head: {library} is not importable; left out", file=sys.stderr)
                continue
            env = dict(os.environ)
            for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
                if blas:
                    env[name] = blas
                else:
                    env.pop(name, None)
            result = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", library, str(threads), str(d), str(iterations)],
                                    env=env, capture_output=True, text=True, check=True)
            row = json.loads(result.stdout.strip().splitlines()[-1])
            row["cores"] = cores
            print(json.dumps(row), file=out, flush=True)
            print(f"  d={d} {library} threads={threads or cores}: {row['seconds_per_iteration']:.3f} s per iteration", file=sys.stderr)


if __name__ == "__main__":
    main()
