"""The scale-out model of distributed Baum-Welch, from results/distributed/runs.jsonl.

Usage: model.py RUNS.jsonl OUT_DIR   (writes OUT_DIR/README.md and OUT_DIR/speedup.png)

Per iteration, P nodes (each node as the measured machine: one process, 2 threads):
  T_1(F) = c F + m
  T_P(F) = c F_max(P) + m                           compute: the largest rank's frames, the M-step on every rank
         + alpha log2 P                             the barrier that ends the E-step
         + L (alpha + beta S + t_merge)             the statistics up the tree: L = ceil(log2 min(P, B)) levels
         + alpha log2 P + 2 beta S                  the root broadcast (scatter + allgather)
with F frames in B = ceil(F / F_b) statistics blocks of F_b frames (the last one shorter), F_max(P) the
frames of the largest rank when contiguous blocks are dealt out as avmap does (each rank's first block
the boundary nearest to r/P of the frames), S the bytes of one tree node
(2 + N^2 + N + K (3 + d + d(d+1)/2) doubles: log-likelihood, transition and initial counts, the component
moments), c and m measured on localhost, t_merge = 3 S / (5 GB/s) (a merge reads two nodes, writes one).
S does not grow with the corpus: what crosses the network per iteration is independent of F.
"""
import copy
import json
import math
import statistics
import sys
from pathlib import Path

BLOCK_FRAMES = 46 * 180  # the first set of whole 180-frame sequences with >= 8192 frames
NETWORKS = {"10 Gb/s Ethernet (TCP)": (30e-6, 8 / 10e9), "100 Gb/s InfiniBand": (2e-6, 8 / 100e9)}
NODES = (8, 64, 256)
MERGE_RATE = 5e9


def median_phase(run, key):
    return statistics.median(i["phase_seconds"][key] for i in run["iterations"][1:])


def compute_seconds(run):
    return statistics.median(sum(v for k, v in i["phase_seconds"].items() if k not in ("waiting", "exchange"))
                             for i in run["iterations"][1:])


def node_bytes(d, n, m, covariance="full"):
    k = n * m
    return 8 * (2 + n * n + n + k * (3 + d + (d * (d + 1) // 2 if covariance == "full" else d)))


def largest_share(frames, p):
    """The frames of the busiest rank: assign_blocks in hmm/src/baum_welch.cpp for equal blocks and a short last one."""
    blocks = -(-frames // BLOCK_FRAMES)
    before = lambda b: min(b * BLOCK_FRAMES, frames)
    first, largest = 0, 0
    for r in range(1, p + 1):
        if r == p:
            nxt = blocks
        else:
            target = frames * r / p
            nxt = max(first, min(blocks, round(target / BLOCK_FRAMES)))
            # round() picks the nearer of two boundaries except at the short last block: check both
            for b in (math.floor(target / BLOCK_FRAMES), math.ceil(target / BLOCK_FRAMES)):
                b = max(first, min(blocks, b))
                if abs(before(b) - target) < abs(before(nxt) - target):
                    nxt = b
        largest = max(largest, before(nxt) - before(first))
        first = nxt
    return largest, blocks


class Config:
    def __init__(self, runs):
        by = {(r["ranks"], r["threads"]): r for r in runs}
        one, node, two = by[(1, 1)], by[(1, 2)], by[(2, 1)]
        self.d, self.n, self.m, self.frames = one["d"], one["N"], one["M"], one["frames"]
        self.label = "COMB-48" if self.d == 154 else f"d={self.d} N={self.n} M={self.m}"
        self.seconds = {key: statistics.median(i["seconds"] for i in r["iterations"][1:]) for key, r in by.items()}
        # Per-frame compute c and M-step m of a node (1 × 2) and of one core (1 × 1).
        self.m_step = median_phase(node, "maximization")
        self.c = (compute_seconds(node) - self.m_step) / self.frames
        self.m_step_core = median_phase(one, "maximization")
        self.c_core = (compute_seconds(one) - self.m_step_core) / self.frames
        self.s = node_bytes(self.d, self.n, self.m)
        self.measured_reduced = two["iterations"][1]["reduced_bytes"]
        assert self.measured_reduced == self.s, (self.label, self.measured_reduced, self.s)
        self.measured_exchanged = two["iterations"][1]["exchanged_bytes"]
        self.exchange = median_phase(two, "exchange")
        self.waiting = median_phase(two, "waiting")
        self.compute_two = compute_seconds(two)

    def t1(self, frames):
        return self.c * frames + self.m_step

    def tp(self, frames, p, alpha, beta, core=False):
        c, m_step = (self.c_core, self.m_step_core) if core else (self.c, self.m_step)
        largest, blocks = largest_share(frames, p)
        levels = math.ceil(math.log2(min(p, blocks))) if min(p, blocks) > 1 else 0
        t = c * largest + m_step
        t += alpha * math.log2(p)
        t += levels * (alpha + beta * self.s + 3 * self.s / MERGE_RATE)
        t += alpha * math.log2(p) + 2 * beta * self.s
        return t

    def speedup(self, frames, p, alpha, beta):
        return self.t1(frames) / self.tp(frames, p, alpha, beta)


def pays(cfg, p, alpha, beta, efficiency):
    """The smallest corpus (frames, in whole blocks) at which P nodes reach the parallel efficiency."""
    f = BLOCK_FRAMES
    while f < 10**9:
        if cfg.speedup(f, p, alpha, beta) >= efficiency * p:
            return f
        f = max(f + BLOCK_FRAMES, int(f * 1.01))
    return None


def pays_rows(cfg, label):
    """Table rows, one per network: the frames for 50 % / 90 % efficiency on each number of nodes."""
    rows = []
    for name, (alpha, beta) in NETWORKS.items():
        cells = []
        for p in NODES:
            half, most = pays(cfg, p, alpha, beta, 0.5), pays(cfg, p, alpha, beta, 0.9)
            cells.append(" / ".join(f"{v / 1e6:.2f}M" if v else "never" for v in (half, most)))
        rows.append(f"| {label} | {name.split(' (')[0]} | " + " | ".join(cells) + " |")
    return rows


def fit_localhost(configs):
    """alpha, beta of localhost from the measured reduction times at P = 2 (least squares on one node's bytes)."""
    xs = [c.s for c in configs]
    ys = [c.exchange for c in configs]
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    if my - b * mx < 0:  # no negative latency: through the origin
        return 0.0, sum(x * y for x, y in zip(xs, ys)) / sum(x * x for x in xs)
    return my - b * mx, b


def summary(configs):
    comb = next(c for c in configs if c.d == 154)
    net10, net100 = NETWORKS["10 Gb/s Ethernet (TCP)"], NETWORKS["100 Gb/s InfiniBand"]
    return (f"COMB-48 reduces {comb.s / 1e6:.2f} MB per iteration whatever the corpus; on localhost with 2 ranks the "
            f"reduction took {1e3 * comb.exchange:.1f} ms of a {comb.seconds[(2, 1)]:.3f} s iteration "
            f"({100 * comb.exchange / comb.seconds[(2, 1)]:.1f} %). On the Table II corpus (6 statistics blocks) the "
            f"limit is the blocks, not the network: at most 6 ranks have work. On 10⁷ frames the model gives COMB-48 "
            f"{comb.speedup(10**7, 64, *net10):.0f}× / {comb.speedup(10**7, 256, *net10):.0f}× on 64 / 256 nodes at "
            f"10 Gb/s and {comb.speedup(10**7, 64, *net100):.0f}× / {comb.speedup(10**7, 256, *net100):.0f}× at 100 Gb/s.")


def main():
    runs = [json.loads(line) for line in open(sys.argv[1])]
    out = Path(sys.argv[2])
    groups = {}
    for r in runs:
        groups.setdefault((r["d"], r["N"], r["M"]), []).append(r)
    configs = [Config(g) for _, g in sorted(groups.items(), key=lambda kv: (kv[0][0] == 154, kv[0]))]
    a_loc, b_loc = fit_localhost(configs)
    lines = ["# Distributed Baum-Welch: what one iteration exchanges, and when distributing pays", "",
             "Regenerate: `results/distributed/run.sh` (after `scripts/build.sh native`; about 2.5 minutes). Measured on",
             "localhost (this 2-core machine, OpenMPI shared memory), synthetic data of the Table II shape: 240",
             f"sequences × 180 frames = 43,200 frames, full covariances, {len(runs[0]['iterations'])} iterations, medians of "
             f"iterations 2–{len(runs[0]['iterations'])}. The machine is shared: timings vary by ±20 % between runs.",
             "`ranks × threads`: one process with 1 or 2 threads, or `mpirun -np 2` with one thread each.", "",
             "In short: " + summary(configs), "",
             "## Measured per iteration", "",
             "| model | 1×1 s | 1×2 s | 2×1 s | reduced S | rank 0 sent+received | waiting | reduction | compute 2×1 |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for c in configs:
        lines.append(f"| {c.label} | {c.seconds[(1, 1)]:.4f} | {c.seconds[(1, 2)]:.4f} | {c.seconds[(2, 1)]:.4f} | "
                     f"{c.s / 1e6:.3f} MB | {c.measured_exchanged / 1e6:.3f} MB | "
                     f"{1e3 * c.waiting:.2f} ms | {1e3 * c.exchange:.2f} ms | {c.compute_two:.4f} s |")
    lines += ["",
              "*reduced S*: one node of the reduction tree, the statistics of one iteration: 2 + N² + N + K·(3 + d +",
              "d(d+1)/2) doubles (COMB-48: 4.64 MB), whatever the corpus size and the number of ranks; *rank 0",
              "sent+received*: the node it received from rank 1 and the broadcast root; *waiting*: rank 0's, at the",
              "barrier that ends the E-step (rank 0 holds the larger share here, 24,840 of 43,200 frames, so it waits",
              "for nobody; rank 1 waits); *reduction*: the merges across ranks, the node received and",
              "the root broadcast; *compute 2×1*: the rest of rank 0's iteration.", "",
              f"Fitted on localhost: reduction ≈ {1e6 * a_loc:.0f} µs + S / {1e-9 / b_loc:.2f} GB/s (it carries the node",
              "twice, once up the tree and once in the broadcast, plus one merge).", ""]
    lines += ["## The model", "", "```", __doc__.split("\n\n", 1)[1].strip(), "```", "",
              "Networks assumed: 10 Gb/s Ethernet with TCP (α = 30 µs, β = 0.8 ns/B) and 100 Gb/s InfiniBand",
              "(α = 2 µs, β = 0.08 ns/B). A node computes as the measured machine (c, m from its 1×2 runs); a",
              "faster node shrinks c and moves every crossover below to larger corpora in proportion.", "",
              "Statistics blocks hold at least 8192 frames (here 46 sequences, 8,280 frames), so P nodes need P",
              "blocks to all have work, and a rank's share is whole blocks: on the Table II corpus (43,200 frames:",
              "five blocks and one of 1,800 frames) two ranks split 24,840 / 18,360 frames and no more than 6 help.", "",
              "### Speed-up on the Table II corpus (43,200 frames) and on 10⁶ and 10⁷ frames", "",
              "| model | network | " + " | ".join(f"P={p} @ {f}" for f in ("43.2k", "1M", "10M") for p in NODES) + " |",
              "|---|---|" + "---:|" * 9]
    for c in configs:
        for name, (alpha, beta) in NETWORKS.items():
            cells = [f"{c.speedup(f, p, alpha, beta):.1f}" for f in (43200, 10**6, 10**7) for p in NODES]
            lines.append(f"| {c.label} | {name.split(' (')[0]} | " + " | ".join(cells) + " |")
    lines += ["", "### The corpus size at which distributing pays", "",
              "Frames at which P nodes reach 50 % and 90 % parallel efficiency (speed-up ≥ P/2, ≥ 0.9 P).", "",
              "| model | network | " + " | ".join(f"P={p} 50 % / 90 %" for p in NODES) + " |",
              "|---|---|" + "---:|" * len(NODES)]
    for c in configs:
        lines += pays_rows(c, c.label)
    comb = configs[-1]
    lines += ["", "At 100 frames/s, 10⁶ frames are 2.8 hours of speech.", "",
              "A node 16× faster than the measured 2-core machine (32 cores) computes its share in 1/16 of the",
              "time while the network costs stay: the same table with c and m divided by 16.", "",
              "| model | network | " + " | ".join(f"P={p} 50 % / 90 %" for p in NODES) + " |",
              "|---|---|" + "---:|" * len(NODES)]
    for c in configs:
        if (c.d, c.n, c.m) not in ((14, 48, 8), (154, 48, 1)):
            continue
        fast = copy.copy(c)
        fast.c, fast.m_step = c.c / 16, c.m_step / 16
        lines += pays_rows(fast, c.label)
    lines += [""]
    # The model against localhost: P = 2 with the fitted localhost alpha, beta.
    lines += ["### The model against the measurement (P = 2 on localhost, fitted α, β)", "",
              "| model | measured 2×1 s | model s |", "|---|---:|---:|"]
    for c in configs:
        lines.append(f"| {c.label} | {c.seconds[(2, 1)]:.4f} | {c.tp(c.frames, 2, a_loc, b_loc, core=True):.4f} |")
    lines += ["", "(A 2×1 rank has one core: c and m from the 1×1 run. Two processes on two cores also share the",
              "memory bandwidth and the MPI progress polling, which the model does not have.)", ""]
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        frames = [int(BLOCK_FRAMES * 10 ** (k / 20)) for k in range(0, 101)]
        small = next(c for c in configs if (c.d, c.n, c.m) == (14, 48, 8))
        for ax, (name, (alpha, beta)) in zip(axes, NETWORKS.items()):
            for p, colour in zip(NODES, ("tab:blue", "tab:orange", "tab:green")):
                ax.plot(frames, [comb.speedup(f, p, alpha, beta) for f in frames], color=colour, label=f"COMB-48, {p} nodes")
                ax.plot(frames, [small.speedup(f, p, alpha, beta) for f in frames], color=colour, ls="--",
                        label=f"d=14 N=48 M=8, {p} nodes")
                ax.axhline(p, color=colour, ls=":", lw=0.8)
            ax.axvline(43200, color="grey", lw=0.8)
            ax.text(43200, 1.2, " Table II corpus", color="grey", fontsize=8)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("corpus frames")
            ax.set_title(name)
            ax.grid(True, which="major", lw=0.3)
        axes[0].set_ylabel("speed-up per iteration over one node")
        axes[1].legend(fontsize=7, loc="upper left")
        fig.suptitle("Distributed Baum-Welch, modelled from localhost measurements")
        fig.tight_layout()
        fig.savefig(out / "speedup.png", dpi=110)
        lines += ["![speed-up](speedup.png)", ""]
    except ImportError:
        lines += ["(matplotlib is missing: no plot)", ""]
    (out / "README.md").write_text("\n".join(lines))
    print(f"wrote {out / 'README.md'}")


main()
