#!/usr/bin/python3
"""results/table2.md from bench/table2's JSON, beside Fu et al. 2005 Table II."""
import json
import os
import sys

# Table II (seconds). Training: the text extraction has three columns under "LMS-HMM" labelled
# LDA, LPC, LDA; we compare with the first two (LDA, LPC) and show the third as printed.
PAPER_TRAIN = {(5, 1): (59, 86, 73), (12, 2): (74, 162, 93), (24, 4): (97, 278, 140), (48, 8): (240, 648, 246)}
# Synthesis of 15 test sentences (LDA, LPC): R-HMM, LMS-HMM, HMMI (EM fine-tuning only).
PAPER_SYNTH = {
    (5, 1): {"rhmm": (2.6, 2.9), "lms": (1.8, 11), "hmmi_fine_tuning": (1.2, 2.4)},
    (12, 2): {"rhmm": (2.7, 2.9), "lms": (2.1, 12), "hmmi_fine_tuning": (1.6, 4.6)},
    (24, 4): {"rhmm": (2.7, 2.9), "lms": (2.0, 13), "hmmi_fine_tuning": (3.1, 9.2)},
    (48, 8): {"rhmm": (2.9, 2.9), "lms": (2.2, 14), "hmmi_fine_tuning": (5.8, 17.6)},
}
NAMES = {"rhmm": "R-HMM", "lms": "LMS-HMM", "hmmi": "HMMI (LMS start + EM)", "hmmi_fine_tuning": "HMMI (EM fine-tuning only)"}


def ratio(paper, ours):
    return f"{paper / ours:,.0f}×" if ours > 0 else "—"


def main(path, out):
    with open(path) as f:
        data = json.load(f)
    m = data["machine"]
    threads = [str(t) for t in (1, m["cores"])] if m["cores"] > 1 else ["1"]
    lines = ["# Table II on this machine", "",
             "Regenerate: `results/table2/run.sh` (`bench/table2.cpp`, then `results/table2/make_table.py`).", "",
             f"Machine: {m['cpu']}, {m['cores']} cores. Each time is the median of {data['repetitions']} runs in one",
             "invocation. Training: `train_av_model` (visual PCA, normaliser, LDA where used, k-means++ start and",
             "Baum-Welch to a relative log-likelihood change of 1e-4 or 100 iterations), one full-covariance joint",
             "HMM (LMS-HMM's, which HMMI shares); R-HMM's visual HMM alongside. Synthesis: 15 test sentences one",
             "after another on 1 thread, features already extracted. Ratio = paper seconds / avmap seconds (the",
             "paper: a 2005 \"high-end PC workstation\", same data size, average of three sessions). The paper's",
             "iteration counts are not given, so the training ratio compares whole trainings as each code",
             "converges; the per-iteration column is what does not depend on that. In the stem-CXYF section the",
             "paper's seconds are still those of its own 240-sentence data (three times as many frames as ours), so",
             "its ratios are not like for like.", ""]
    for case in data["cases"]:
        lines += [f"## {case['name']}: {case['train_sentences']} training sentences ({case['train_frames']} frames), "
                  f"{case['test_sentences']} test sentences ({case['test_frames']} frames)", ""]
        head = "| features | N | M | paper LMS-HMM (s) |"
        for t in threads:
            head += f" LMS-HMM {t} thr (s) | its | s/it | ratio {t} thr |"
        head += " R-HMM " + threads[-1] + " thr (s) |"
        lines += [head, "|" + "---|" * (4 + 4 * len(threads) + 1)]
        for row in case["rows"]:
            key = (row["N"], row["M"])
            paper = PAPER_TRAIN[key][0 if row["features"] == "lda" else 1]
            line = f"| {row['features'].upper()} | {row['N']} | {row['M']} | {paper} |"
            for t in threads:
                r = row["train"]["lms"][t]
                line += f" {r['seconds']:.2f} | {r['iterations']}{'' if r['converged'] else ' (cap)'} | {r['seconds_per_iteration']:.3f} | {ratio(paper, r['seconds'])} |"
            line += f" {row['train']['rhmm'][threads[-1]]['seconds']:.2f} |"
            lines.append(line)
        lines += ["", "| method | N | M | paper LDA (s) | avmap LDA (s) | ratio | paper LPC (s) | avmap LPC (s) | ratio | HMMI EM its/sentence (LDA, LPC) |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        by = {(r["features"], r["N"], r["M"]): r for r in case["rows"]}
        for method in ("rhmm", "lms", "hmmi_fine_tuning", "hmmi"):
            for key, paper in PAPER_SYNTH.items():
                lda, lpc = by.get(("lda",) + key), by.get(("lpc",) + key)
                if not lda or not lpc:
                    continue
                a, b = lda["synthesis"][method]["seconds"], lpc["synthesis"][method]["seconds"]
                p = paper.get(method)
                its = f"{lda['synthesis']['hmmi']['hmmi_iterations_per_sentence']:.1f}, {lpc['synthesis']['hmmi']['hmmi_iterations_per_sentence']:.1f}" if method.startswith("hmmi") else ""
                lines.append(f"| {NAMES[method]} | {key[0]} | {key[1]} | {p[0] if p else '—'} | {a:.4f} | {ratio(p[0], a) if p else '—'} | "
                             f"{p[1] if p else '—'} | {b:.4f} | {ratio(p[1], b) if p else '—'} | {its} |")
        lines.append("")
    lines += ["The paper's third training column (73, 93, 140, 246 s) is printed under a second \"LDA\" label in the",
              "text we have; it is not used above. HMMI fine-tuning = HMMI time − LMS-HMM time (the EM runs from the",
              "LMS-HMM estimate), which is what the paper's HMMI column reports.", ""]
    with open(out + ".tmp", "w") as f:
        f.write("\n".join(lines))
    os.replace(out + ".tmp", out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
