#!/usr/bin/python3
"""Figures and exponent table of results/scaling/ from bench_scaling's JSON (medians)."""
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PHASES = ["s_densities", "s_forward_backward", "s_statistics", "s_maximization"]
PHASE_NAMES = {"s_densities": "densities", "s_forward_backward": "forward-backward", "s_statistics": "statistics",
               "s_maximization": "M-step", "total": "whole iteration"}
BASE = {"T": 43200, "d": 14, "N": 24, "M": 1, "threads": 1}
# The cost model's exponent of each phase in each variable (SPEC §5): densities and statistics T·N·M·d²,
# forward-backward T·N² (with a T·N·M part: the log-sum over mixtures), the M-step N·M·d³.
MODEL = {"T": {"s_densities": 1, "s_forward_backward": 1, "s_statistics": 1, "s_maximization": 0},
         "N": {"s_densities": 1, "s_forward_backward": 2, "s_statistics": 1, "s_maximization": 1},
         "M": {"s_densities": 1, "s_forward_backward": 0, "s_statistics": 1, "s_maximization": 1},
         "d": {"s_densities": 2, "s_forward_backward": 0, "s_statistics": 2, "s_maximization": 3}}


def parse(name):
    parts = name.split("/")
    args = {}
    for p in parts[1:]:
        if ":" in p:
            k, v = p.split(":")
            if k in BASE:
                args[k] = int(v)
    return args


def slope(xs, ys):
    lx = [math.log(x) for x in xs]
    ly = [math.log(max(y, 1e-12)) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    sxx = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sxx if sxx > 0 else float("nan")


def main():
    data = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    points, gemm, peak = [], {}, {}
    for b in data["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        if b["name"].startswith("FMA_peak"):
            peak[int(b["name"].split("threads:")[1].split("/")[0].split("_")[0])] = b.get("GFLOPS")
            continue
        if b["name"].startswith("GEMM"):
            gemm[int(b["name"].split("threads:")[1].split("/")[0].split("_")[0])] = b.get("GFLOPS", b.get("gemm_GFLOPS"))
            continue
        a = parse(b["run_name"] if "run_name" in b else b["name"])
        p = dict(a)
        p["total"] = b["real_time"] / 1000.0  # ms → s
        for ph in PHASES:
            p[ph] = b[ph]
        p["of_gemm"] = b["of_gemm"]
        p["of_peak"] = b.get("of_peak_iteration", float("nan"))
        points.append(p)

    def series(var):
        others = {k: v for k, v in BASE.items() if k != var}
        rows = [p for p in points if all(p[k] == v for k, v in others.items())]
        return sorted(rows, key=lambda p: p[var])

    lines = ["# How a Baum-Welch iteration scales", "",
             f"`bench/bench_scaling.cpp`, medians of 3 repetitions, this machine ({data['context'].get('num_cpus')} CPUs at "
             f"{data['context'].get('mhz_per_cpu')} MHz, {data['context'].get('date', '')[:10]}); one variable at a time around T = 43,200 "
             "frames (sequences of 180), d = 14, N = 24, M = 1, one thread, full covariances, synthetic data from a random model of the "
             "same size. Regenerate: `results/scaling/run.sh`.", "",
             "## Fitted exponents (log-log slope of seconds per iteration) beside the cost model's", "",
             "| variable | range | " + " | ".join(PHASE_NAMES[p] for p in PHASES) + " | whole iteration |",
             "|---|---|" + "---|" * (len(PHASES) + 1)]
    fig, axes = plt.subplots(1, 5, figsize=(22, 4.4))
    for ax, var in zip(axes, ["T", "N", "M", "d"]):
        rows = series(var)
        xs = [p[var] for p in rows]
        cells = []
        for ph in PHASES + ["total"]:
            ys = [p[ph] for p in rows]
            s = slope(xs, ys)
            model = MODEL[var].get(ph)
            cells.append(f"{s:.2f}" + (f" ({model})" if model is not None else ""))
            ax.loglog(xs, ys, marker="o", label=f"{PHASE_NAMES[ph]} ({s:.2f})", lw=2 if ph == "total" else 1)
        lines.append(f"| {var} | {xs[0]}–{xs[-1]} | " + " | ".join(cells) + " |")
        ax.set_xlabel(var)
        ax.set_ylabel("seconds per iteration")
        ax.set_title(f"against {var} (fitted exponent)")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
    threads = sorted([p for p in points if p["d"] == 40 and p["M"] == 4], key=lambda p: p["threads"])
    if threads:
        one = threads[0]["total"]
        axes[4].plot([p["threads"] for p in threads], [one / p["total"] for p in threads], marker="o", label="speed-up")
        axes[4].plot([p["threads"] for p in threads], [p["threads"] for p in threads], ls="--", color="grey", label="ideal")
        axes[4].set_xlabel("threads")
        axes[4].set_ylabel("speed-up over one thread")
        axes[4].set_title("d = 40, N = 24, M = 4")
        axes[4].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "scaling.png"), dpi=90)
    lines += ["", "(In parentheses: the cost model's exponent; SPEC §5.)", "",
              "## Per point", "", "| T | d | N | M | threads | seconds | densities | forward-backward | statistics | M-step | of GEMM | of peak |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in sorted(points, key=lambda p: (p["threads"], p["T"], p["d"], p["N"], p["M"])):
        lines.append(f"| {p['T']} | {p['d']} | {p['N']} | {p['M']} | {p['threads']} | {p['total']:.4f} | " +
                     " | ".join(f"{p[ph]:.4f}" for ph in PHASES) + f" | {p['of_gemm']:.2f} | {p['of_peak']:.3f} |")
    if threads:
        lines += ["", "## Threads (d = 40, N = 24, M = 4)", "", "| threads | seconds | speed-up |", "|---|---|---|"]
        for p in threads:
            lines.append(f"| {p['threads']} | {p['total']:.4f} | {threads[0]['total'] / p['total']:.2f} |")
    lines += ["", f"Same run's GEMM rate (GFLOPS by threads): {', '.join(f'{k}: {v:.1f}' for k, v in sorted(gemm.items()) if v)}; "
              f"FMA peak: {', '.join(f'{k}: {v:.1f}' for k, v in sorted(peak.items()) if v)}. `of GEMM`: nominal flops (SPEC §5) over the "
              "GEMM rate; `of peak`: the iteration's executed flops over the FMA peak (bench/training_setup.cpp says what is counted).", "",
              "![scaling](scaling.png)"]
    open(os.path.join(out, "tables.md"), "w").write("\n".join(lines) + "\n")
    print(f"wrote {out}/tables.md and {out}/scaling.png")


if __name__ == "__main__":
    main()
