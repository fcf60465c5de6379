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
    print("the same number of threads (each thread multiplying its own 1024×1024 pair); `of_peak` the same")
    print("flops over the same run's FMA peak with as many threads (the machine's ceiling, not Eigen's).\n")
    print(f"Machine: {context.get('host_name', '?')}, {context.get('num_cpus')} CPUs at "
          f"{context.get('mhz_per_cpu')} MHz, {context.get('date', '')}; build type "
          f"{context.get('library_build_type', '?')} of Google Benchmark.")
    print(f"GEMM: **{gemm1:.1f} GFLOP/s** on 1 thread, **{gemm2:.1f} GFLOP/s** on 2 threads.")
    peaks = {n: b for n, b in {**kernels, **hmm}.items() if n.startswith("FMA_peak/") and b.get("active") == 1}
    peak = {int(args(n)["threads"]): b["GFLOPS"] for n, b in peaks.items()}
    target = next((n.split("/")[1] for n in peaks), "?")
    if peak:
        print(f"FMA peak ({target}, `bench/fma_peak.hpp`: 12 independent FMA chains per thread): "
              + ", ".join(f"**{g:.1f} GFLOP/s** on {t} thread{'s' if t > 1 else ''}" for t, g in sorted(peak.items()))
              + f"; GEMM is {gemm1 / peak.get(1, float('nan')):.2f} of it on 1 thread, {gemm2 / peak.get(2, float('nan')):.2f} on 2.")
    print()

    print("## Batched full-covariance log-density kernel (1 thread, 2048 frames)\n")
    print("GFLOPS counts the flops each form executes: Cholesky 2·T·K·d², natural 2·T·K·(1 + d + d(d+1)/2).")
    print("`speed vs Cholesky` compares wall time. The engine's automatic choice takes the natural form")
    print("for K ≥ 20 components. `single`: the natural form in single precision (`--precision single`), its")
    print("speed over the double natural form and its rate over the same run's float FMA peak.\n")
    print("| d | K | Cholesky GFLOPS | of_gemm | of_peak | natural GFLOPS | of_gemm | of_peak | natural speed vs Cholesky | single speed vs natural | single of float peak |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, b in kernels.items():
        if not name.startswith("log_density_cholesky"):
            continue
        a = args(name)
        n = kernels.get(name.replace("cholesky", "natural/double"))
        f = kernels.get(name.replace("cholesky", "natural/single"))
        single = f"{n['real_time'] / f['real_time']:.2f}× | {f['of_single_peak']:.2f}" if f else " | "
        print(f"| {a['d']} | {a['K']} | {b['GFLOPS']:.1f} | {b['of_gemm']:.2f} | {b.get('of_peak', float('nan')):.2f} | "
              f"{n['GFLOPS']:.1f} | {n['of_gemm']:.2f} | {n.get('of_peak', float('nan')):.2f} | {b['real_time'] / n['real_time']:.2f}× | "
              f"{single} |")
    for bench, title, count, note in (
            ("forward_backward_frames", "Forward-backward", "6·T·N²", ""),
            ("viterbi_frames", "Viterbi", "2·T·N², an add and a compare",
             " G = 1 is `hmm::viterbi`, one sequence at a time; G = 8 `hmm::viterbi_group`, what `decode` runs.")):
        rows = [(args(name), b) for name, b in hmm.items() if name.startswith(bench)]
        if not rows:
            continue
        print(f"\n## {title} (1 thread, 240 × 180 frames, from precomputed log-densities)\n")
        print(f"G sequences in lock-step (G = 1: one at a time).{note} Speed-up: G = 8 over G = 1 of the same run.\n")
        print(f"| N | G | frames/s | GFLOPS ({count}) | of_gemm | of_peak | speed-up |")
        print("|---|---|---|---|---|---|---|")
        alone = {a["N"]: b for a, b in rows if a.get("G") == 1}
        for a, b in sorted(rows, key=lambda r: (r[0].get("G", 1), r[0]["N"])):
            one = alone.get(a["N"])
            speedup = f"{one['real_time'] / b['real_time']:.2f}×" if one is not None and a.get("G") != 1 else ""
            print(f"| {a['N']} | {a.get('G', 1)} | {b['frames_per_second'] / 1e6:.2f} M | {b['GFLOPS']:.1f} | {b['of_gemm']:.3f} | "
                  f"{b.get('of_peak', float('nan')):.3f} | {speedup} |")
    print("\n## One Baum-Welch iteration, 240 sequences × 180 frames (43,200 frames), full covariance\n")
    print("Steady-state iteration of a trainer (E-step, M-step, re-factorisation). GFLOPS and of_gemm")
    print("count the nominal 3·T·N·M·d² flops of the Cholesky formulation (SPEC §5), so of_gemm > 1 means")
    print("the engine does less work than that formulation at GEMM speed. `stats` is the fraction of")
    print("(frame, component) pairs the posterior threshold kept.\n")
    print("| d | N | M | threads | seconds | nominal GFLOPS | of_gemm | 2-thread speed-up | form | stats | densities / fb / stats / M-step (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = [(args(n), n, b) for n, b in hmm.items() if n.startswith("baum_welch_iteration/")]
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

    if any("of_peak_iteration" in b for _, _, b in rows):
        print("\n## The same iterations against the FMA peak (executed flops)\n")
        print("Executed flops per phase over the same run's FMA peak with as many threads (`bench/training_setup.cpp`):")
        print("densities natural 2·T·K·(1 + d + d(d+1)/2) or Cholesky 2·T·K·d²; forward-backward 6·T·N²; statistics")
        print("the kept pairs' 2d + d(d+1); M-step K·(4/3)·d³. `iteration` is their sum over the iteration's time.\n")
        print("| d | N | M | threads | iteration of_peak | densities | forward-backward | statistics | M-step | GFLOP densities / fb / stats |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for a, name, b in rows:
            gflop = " / ".join(f"{b['GFLOP_' + k]:.2f}" for k in ("densities", "forward_backward", "statistics"))
            print(f"| {a['d']} | {a['N']} | {a['M']} | {a['threads']} | {b['of_peak_iteration']:.3f} | {b['of_peak_densities']:.3f} | "
                  f"{b['of_peak_forward_backward']:.3f} | {b['of_peak_statistics']:.3f} | {b['of_peak_maximization']:.3f} | {gflop} |")

    single = [(args(n), b) for n, b in hmm.items() if n.startswith("baum_welch_iteration_single/")]
    if single:
        print("\n## The same iteration with single-precision natural-form densities\n")
        print("`TrainingOptions::precision` / `--precision single`: the natural form's features, weights and packed product")
        print("in float (each chunk's sums added in double), log-densities returned and statistics accumulated in double. Speed-up over the double row")
        print("above of the same run; what it changes: `precision.md`.\n")
        print("| d | N | M | threads | seconds | nominal of_gemm | speed-up over double | densities (ms) |")
        print("|---|---|---|---|---|---|---|---|")
        single.sort(key=lambda r: (r[0]["d"], r[0]["N"], r[0]["M"], r[0]["threads"]))
        for a, b in single:
            exact = times.get((a["d"], a["N"], a["M"], a["threads"]))
            speedup = f"{exact / b['real_time']:.2f}×" if exact else ""
            print(f"| {a['d']} | {a['N']} | {a['M']} | {a['threads']} | {b['real_time'] / 1e3:.4f} | {b['of_gemm']:.2f} | {speedup} | "
                  f"{1e3 * b['s_densities']:.1f} |")

    # The targets of issue 13 that these benchmarks check.
    comb = next((b for a, _, b in rows if (a["d"], a["N"], a["M"], a["threads"]) == (154, 48, 1, 2)), None)
    small = next((b for a, _, b in rows if (a["d"], a["N"], a["M"], a["threads"]) == (14, 48, 8, 1)), None)
    print("\n## Targets\n")
    print("| target | measured here |")
    print("|---|---|")
    if comb:
        print(f"| COMB-48 (d = 154, N = 48, M = 1) on 2 threads: ≤ 0.5 s, nominal of_gemm ≥ 2.5 | {comb['real_time'] / 1e3:.3f} s, "
              f"of_gemm {comb['of_gemm']:.2f} |")
    natural = {a["K"]: b for a, b in ((args(n), b) for n, b in kernels.items() if n.startswith("log_density_natural/double/d:154/"))}
    natural_single = {a["K"]: b for a, b in ((args(n), b) for n, b in kernels.items() if n.startswith("log_density_natural/single/d:154/"))}
    if natural:
        cells = ", ".join(f"K = {k}: {b['of_gemm']:.2f}" for k, b in sorted(natural.items()) if k >= 24)
        print(f"| natural-form density kernel at d = 154, K ≥ 24: ≥ 0.9 of GEMM (1 thread) | {cells} |")
        cells = ", ".join(f"K = {k}: {b['of_peak']:.2f}" for k, b in sorted(natural.items()) if k >= 24)
        print(f"| the same kernel in double: ≥ 0.9 of the FMA peak (issue 27) | {cells} |")
    if natural and natural_single:
        cells = ", ".join(f"K = {k}: {natural[k]['real_time'] / b['real_time']:.2f}× ({b['of_single_peak']:.2f} of the float peak)"
                          for k, b in sorted(natural_single.items()) if k >= 24 and k in natural)
        print(f"| the same kernel in single: ≥ 1.8× double (issue 27) | {cells} |")
    if small:
        total = sum(small[k] for k in ("s_densities", "s_forward_backward", "s_statistics", "s_maximization"))
        print(f"| d = 14, N = 48, M = 8, 1 thread: statistics ≤ 1/3 of the iteration | {1e3 * small['s_statistics']:.1f} of "
              f"{1e3 * total:.1f} ms = {small['s_statistics'] / total:.2f} |")


def precision_table(path):
    with open(path) as f:
        runs = json.load(f)
    print("# Single against double precision densities\n")
    print("Regenerate with `results/engine/run.sh` (`bench/precision_deviation`: the Table II data size,")
    print("240 × 180 frames sampled from a random model, 10 Baum-Welch iterations from the same k-means")
    print("start in each precision, 2 threads). Relative log-likelihood difference |L_single − L_double| / |L_double|")
    print("per iteration (the largest over the 10); parameters after the 10th: the largest mean difference in")
    print("units of the component's largest standard deviation, and the largest covariance difference")
    print("relative to the component covariance's largest entry. The effect on a mapper's test CC on the")
    print("shared corpus: `precision_cc.md`.\n")
    print("| d | N | M | form | max relative log-likelihood difference | mean difference (sd) | covariance difference |")
    print("|---|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['d']} | {r['N']} | {r['M']} | {r['density']} | {r['max_relative_log_likelihood']:.2e} | "
              f"{r['max_mean_deviation_in_sd']:.2e} | {r['max_relative_covariance_deviation']:.2e} |")
    if "converged" in runs[0]:
        print(f"\n## To convergence: double, single, and mixed (single, finishing in double)\n")
        print(f"Each trained from the same start until the relative change is below {runs[0]['tolerance']:g} (at most "
              f"{runs[0]['cap']} iterations; `--precision double|single|mixed`). Mixed runs single until that holds or the")
        print("log-likelihood falls, then double until it holds between two double iterations. The distances are from")
        print("the converged double model, in the units above.\n")
        print("| d | N | M | mode | iterations (single) | converged | seconds | log-likelihood − double's (relative) | mean distance (sd) | covariance distance |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in runs:
            for c in r["converged"]:
                print(f"| {r['d']} | {r['N']} | {r['M']} | {c['mode']} | {c['iterations']} ({c['single_iterations']}) | "
                      f"{'yes' if c['converged'] else 'no'} | {c['seconds']:.2f} | {c['relative_to_double']:.2e} | "
                      f"{c['mean_deviation_in_sd']:.2e} | {c['relative_covariance_deviation']:.2e} |")
    print("\nPer iteration:\n")
    print("| d | N | M | " + " | ".join(str(i + 1) for i in range(len(runs[0]["iterations"]))) + " |")
    print("|---|---|---|" + "---|" * len(runs[0]["iterations"]))
    for r in runs:
        print(f"| {r['d']} | {r['N']} | {r['M']} | " + " | ".join(f"{i['relative']:.1e}" for i in r["iterations"]) + " |")


def bounded_table(bench_path, fits):
    context, medians = load(bench_path)
    print("# Bounded densities (`hmm fit --bounded-densities`, `TrainingOptions::bounded_densities`)")
    print()
    print("Generated by `results/engine/bounded.sh [DATA]` (medians of the repetitions; ratios are same-run). What is")
    print("guaranteed: `hmm/include/avmap/hmm/density_bound.hpp`.")
    print()
    print(f"Machine: {context.get('num_cpus')} CPUs at {context.get('mhz_per_cpu')} MHz, {context.get('date', '')}.")
    print()
    print("## One Baum-Welch iteration, 240 × 180 frames (bench_hmm, the random full-covariance model)")
    print()
    print("The bounded iteration is the one after a first iteration from the same start (it carries that iteration's")
    print("distances); the exact one is the same iteration. `computed`: the (frame, component) pairs whose density was")
    print("computed; `gap`: (upper bound − log-likelihood) / |log-likelihood|; `deviation`: |bounded − exact| / |exact|")
    print("log-likelihood of the same model.")
    print()
    print("| d | N | M | threads | exact (ms) | bounded (ms) | speed-up | densities exact / bounded (ms) | computed | gap | deviation |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = {}
    for name, b in medians.items():
        a = args(name)
        key = (a["d"], a["N"], a["M"], a["threads"])
        rows.setdefault(key, {})["bounded" if "bounded" in name else "exact"] = b
    for key in sorted(rows):
        r = rows[key]
        if "exact" not in r or "bounded" not in r:
            continue
        e, b = r["exact"], r["bounded"]
        print(f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | {e['real_time']:.1f} | {b['real_time']:.1f} | "
              f"{e['real_time'] / b['real_time']:.2f}× | {1e3 * e['s_densities']:.1f} / {1e3 * b['s_densities']:.1f} | "
              f"{100 * b['exact_fraction']:.1f}% | {b['bound_gap']:.1e} | {b['deviation']:.1e} |")
    if not fits:
        return
    runs = []
    for path in fits:
        with open(path) as f:
            runs.append([json.loads(line) for line in f if line.strip()])
    exact, bounded = runs
    print()
    print("## hmm fit on real COMB features: speaker CXYF, 111 utterances, 22,295 frames, d = 150, N = 48, full")
    print()
    print("15 iterations from the same k-means start, all threads. Each bounded iteration's log-likelihood is certified")
    print("within 1e-10 of that model's exact one (the gap column); the two runs' models drift apart as the skipped")
    print("pairs' statistics (below 1e-17 of their frame) are left out: the last column compares the runs, not the bound.")
    print()
    print("| iteration | exact (s) | bounded (s) | computed | recomputed sequences | gap | bounded vs exact run |")
    print("|---|---|---|---|---|---|---|")
    for x, y in zip(exact, bounded):
        recomputed = sum(int(re.match(r"bounded densities: (\d+|1)", ev).group(1)) if ev.startswith("bounded densities: ") and
                         re.match(r"bounded densities: (\d+)", ev) else 0 for ev in y["events"])
        gap = (y["log_likelihood_bound"] - y["log_likelihood"]) / abs(y["log_likelihood"])
        print(f"| {x['iteration']} | {x['seconds']:.3f} | {y['seconds']:.3f} | {100 * y['exact_fraction']:.1f}% | {recomputed} | "
              f"{gap:.1e} | {abs(y['log_likelihood'] - x['log_likelihood']) / abs(x['log_likelihood']):.1e} |")
    te = sum(x["seconds"] for x in exact[2:]); tb = sum(y["seconds"] for y in bounded[2:])
    print()
    print(f"Iterations 3–{len(exact)}: {te:.2f} s exact, {tb:.2f} s bounded ({te / tb:.2f}×).")


if __name__ == "__main__":
    if sys.argv[1] == "--bounded":
        bounded_table(sys.argv[2], sys.argv[3:])
    elif sys.argv[1] == "--precision":
        precision_table(sys.argv[2])
    else:
        main(sys.argv[1], sys.argv[2])
