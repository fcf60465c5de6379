"""Formats the engine benchmark JSON (Google Benchmark, aggregates) as Markdown."""
import json
import re
import sys


def load(path):
    with open(path) as f:
        data = json.load(f)
    medians = {}
    for b in data["benchmarks"]:
        if b.get("aggregate_name") == "median" or b.get("run_type") == "iteration":
            medians.setdefault(b["run_name"], b)
    return data["context"], medians


def args(name):
    return {k: int(v) for k, v in re.findall(r"(\w+):(\d+)", name)}


def main(kernels_path, hmm_path):
    context, kernels = load(kernels_path)
    _, hmm = load(hmm_path)
    gemm1 = next(b for n, b in {**kernels, **hmm}.items() if n.startswith("GEMM/threads:1"))["GFLOPS"]
    gemm2 = next((b for n, b in hmm.items() if n.startswith("GEMM/threads:2")), {"GFLOPS": float("nan")})["GFLOPS"]
    print("# Engine speed\n")
    print("Regenerate with `results/engine/run.sh` (after `scripts/build.sh native`). Every figure is the")
    print("median of 5 repetitions; `of_gemm` is the rate over the same run's Eigen double GEMM rate with")
    print("the same number of threads (each thread multiplying its own 1024×1024 pair).\n")
    print(f"Machine: {context.get('host_name', '?')}, {context.get('num_cpus')} CPUs at "
          f"{context.get('mhz_per_cpu')} MHz, {context.get('date', '')}; build type "
          f"{context.get('library_build_type', '?')} of Google Benchmark.")
    print(f"GEMM: **{gemm1:.1f} GFLOP/s** on 1 thread, **{gemm2:.1f} GFLOP/s** on 2 threads.\n")

    print("## Batched full-covariance log-density kernel (1 thread, 2048 frames)\n")
    print("GFLOPS counts the flops each form executes: Cholesky 2·T·K·d², natural 2·T·K·(1 + d + d(d+1)/2).")
    print("`speed vs Cholesky` compares wall time. The engine's automatic choice takes the natural form")
    print("for K ≥ 20 components.\n")
    print("| d | K | Cholesky GFLOPS | of_gemm | natural GFLOPS | of_gemm | natural speed vs Cholesky |")
    print("|---|---|---|---|---|---|---|")
    for name, b in kernels.items():
        if not name.startswith("log_density_cholesky"):
            continue
        a = args(name)
        n = kernels.get(name.replace("cholesky", "natural"))
        print(f"| {a['d']} | {a['K']} | {b['GFLOPS']:.1f} | {b['of_gemm']:.2f} | {n['GFLOPS']:.1f} | "
              f"{n['of_gemm']:.2f} | {b['real_time'] / n['real_time']:.2f}× |")
    print("\n## Forward-backward (1 thread, 240 × 180 frames, from precomputed log-densities)\n")
    print("| N | frames/s | GFLOPS (6·T·N²) | of_gemm |")
    print("|---|---|---|---|")
    for name, b in hmm.items():
        if name.startswith("forward_backward_frames"):
            print(f"| {args(name)['N']} | {b['frames_per_second'] / 1e6:.2f} M | {b['GFLOPS']:.1f} | {b['of_gemm']:.3f} |")
    print("\n## One Baum-Welch iteration, 240 sequences × 180 frames (43,200 frames), full covariance\n")
    print("Steady-state iteration of a trainer (E-step, M-step, re-factorisation). GFLOPS and of_gemm")
    print("count the nominal 3·T·N·M·d² flops of the Cholesky formulation (SPEC §5), so of_gemm > 1 means")
    print("the engine does less work than that formulation at GEMM speed. `stats` is the fraction of")
    print("(frame, component) pairs the posterior threshold kept.\n")
    print("| d | N | M | threads | seconds | nominal GFLOPS | of_gemm | 2-thread speed-up | form | stats | densities / fb / stats / M-step (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = [(args(n), n, b) for n, b in hmm.items() if n.startswith("baum_welch_iteration")]
    rows.sort(key=lambda r: (r[0]["d"], r[0]["N"], r[0]["M"], r[0]["threads"]))
    times = {(a["d"], a["N"], a["M"], a["threads"]): b["real_time"] for a, _, b in rows}
    for a, name, b in rows:
        key = (a["d"], a["N"], a["M"])
        speedup = ""
        if a["threads"] == 2 and key + (1,) in times:
            speedup = f"{times[key + (1,)] / b['real_time']:.2f}×"
        phases = " / ".join(f"{1e3 * b[k]:.1f}" for k in ("s_densities", "s_forward_backward", "s_statistics", "s_maximization"))
        print(f"| {a['d']} | {a['N']} | {a['M']} | {a['threads']} | {b['real_time'] / 1e3:.4f} | {b['GFLOPS']:.1f} | "
              f"{b['of_gemm']:.2f} | {speedup} | {b.get('label', '')} | {100 * b['statistics_fraction']:.1f}% | {phases} |")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
