"""Formats bench_mappers JSON as Markdown beside Fu et al. 2005 Table II."""
import json
import re
import sys

# Table II synthesis seconds for 15 test sentences (LDA, LPC): R-HMM, LMS-HMM, HMMI (fine-tuning only).
PAPER = {
    (5, 1): {"rhmm": (2.6, 2.9), "lms": (1.8, 11), "hmmi_fine_tuning": (1.2, 2.4)},
    (12, 2): {"rhmm": (2.7, 2.9), "lms": (2.1, 12), "hmmi_fine_tuning": (1.6, 4.6)},
    (24, 4): {"rhmm": (2.7, 2.9), "lms": (2.0, 13), "hmmi_fine_tuning": (3.1, 9.2)},
    (48, 8): {"rhmm": (2.9, 2.9), "lms": (2.2, 14), "hmmi_fine_tuning": (5.8, 17.6)},
}
NAMES = {"rhmm": "R-HMM", "lms": "LMS-HMM", "hmmi_fine_tuning": "HMMI (fine-tuning only)", "hmmi": "HMMI (whole: Viterbi, LMS start, EM)",
         "lms_mlpg": "LMS-MLPG (beyond the paper)", "hmmi_mlpg": "HMMI-MLPG (whole: Viterbi, LMS-MLPG start, EM)"}


def main(path):
    with open(path) as f:
        data = json.load(f)
    rows = {}
    for b in data["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        method = b["run_name"].split("/")[1]
        a = {k: int(v) for k, v in re.findall(r"(\w+):(\d+)", b["run_name"])}
        rows[(method, a["N"], a["M"], a["D"])] = b
    c = data["context"]
    print("# Synthesis speed of the mappers (Table II sizes)\n")
    print("Regenerate with `results/mappers/run.sh` (after `scripts/build.sh native`); `bench/bench_mappers.cpp`.")
    print("Time to synthesise 15 sentences × 180 frames on **1 thread**, median of 5 repetitions; audio of")
    print("10 dimensions (the paper's LDA) or 36 (LPC with context), 4 visual dimensions; mappers trained for")
    print("10 Baum-Welch iterations on 240 × 180 frames sampled from a random joint HMM of the same size (the")
    print("data are synthetic, so only the timings, not the accuracy, mean anything here). The paper's seconds")
    print("are from its Table II (a 2005 workstation, same data size); the ratio is paper / avmap.\n")
    print(f"Machine: {c.get('num_cpus')} CPUs at {c.get('mhz_per_cpu')} MHz, {c.get('date', '')}.\n")
    print("| method | N | M | avmap LDA-size (s) | paper LDA (s) | ratio | avmap LPC-size (s) | paper LPC (s) | ratio | HMMI iterations/sentence (LDA, LPC) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for method in ("rhmm", "lms", "hmmi_fine_tuning", "hmmi", "lms_mlpg", "hmmi_mlpg"):
        for (n, m), paper in PAPER.items():
            lda, lpc = rows.get((method, n, m, 10)), rows.get((method, n, m, 36))
            if not lda or not lpc:
                continue
            t_lda, t_lpc = lda["real_time"] / 1e3, lpc["real_time"] / 1e3
            its = ""
            if method == "hmmi_fine_tuning":
                its = f"{lda['hmmi_iterations_per_sentence']:.1f}, {lpc['hmmi_iterations_per_sentence']:.1f}"
            if method not in paper:  # the paper reports HMMI's fine-tuning alone
                print(f"| {NAMES[method]} | {n} | {m} | {t_lda:.4f} | — | | {t_lpc:.4f} | — | | |")
                continue
            p_lda, p_lpc = paper[method]
            print(f"| {NAMES[method]} | {n} | {m} | {t_lda:.4f} | {p_lda} | {p_lda / t_lda:.0f}× | {t_lpc:.4f} | {p_lpc} | "
                  f"{p_lpc / t_lpc:.0f}× | {its} |")
    print()
    print("Mappers are prepared once (`CrossModalHmm::prepare`, done by training and loading): the audio densities'")
    print("factors, LMS-HMM's regressions and HMMI's joint form are not recomputed per sentence, HMMI's E-step")
    print("takes the audio part of its densities from the audio marginal LMS-HMM's Viterbi pass evaluated (an EM")
    print("iteration costs T·K·kv², not T·K·(D + kv)²), and the density form is chosen per component. Before")
    print("these (results of 2026-12-13, same machine, N = 48, M = 8, LPC-sized): R-HMM 0.0910 s, LMS-HMM")
    print("0.1762 s, HMMI fine-tuning 1.0221 s. The MLPG mappers' joint model is on [a; v; Δv] (8 visual dimensions),")
    print("and their synthesis adds the block-tridiagonal trajectory solve (SPEC 1.5).")
    print()
    print("HMMI's EM (2026-12-14) keeps one c_tk = P^va_k (a_t − μ^a_k) per sentence in blocks of 8 components, its")
    print("M-step writes the next E-step's linear part frame by frame while the frame's c_tk are in cache, and the")
    print("forward pass and Viterbi take every state's mixture sums in one kernel call. The previous commit and this")
    print("one, built side by side and run alternately (3 rounds, min of 5 repetitions, LPC-sized, N = 48, M = 8):")
    print("HMMI fine-tuning 144/117, 148/106, 165/106 ms; HMMI whole 151/109, 152/111, 173/113 ms; LMS-HMM")
    print("32.6/30.3, 31.5/31.2, 36.5/30.4 ms (old/new). The machine's speed varies by ±25 % between runs of the")
    print("table above; only such interleaved pairs compare two versions.")


if __name__ == "__main__":
    main(sys.argv[1])
