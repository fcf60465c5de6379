#!/usr/bin/python3
"""Tables and figures of the STEM-E2VA study from an `avmap sweep` CSV.

Usage: report.py SWEEP_CSV OUT_DIR table1 | fig2 | fig3 | fig4 | summary
       report.py SWEEP_CSV OUT_DIR best-n --speaker S --method M --features F
       report.py SWEEP_CSV OUT_DIR best-config --speaker S --method M

Every number is the mean over the seeds the sweep holds for a configuration
(the spread over seeds is printed beside it where it matters). CC is pooled
over the frames of all sentences of a split (eq. 8); "mean CC" is the
average of MH's and MW's, the paper's "average correlation coefficient".
"""
import argparse
import collections
import csv
import os
import statistics
import sys

PAPER_METHODS = ["rhmm", "lms", "hmmi"]
METHODS = PAPER_METHODS + ["lms-mlpg", "hmmi-mlpg"]  # and beyond the paper (SPEC 1.5)
METHOD_NAMES = {"rhmm": "R-HMM", "lms": "LMS-HMM", "hmmi": "HMMI", "lms-mlpg": "LMS-MLPG", "hmmi-mlpg": "HMMI-MLPG"}
FEATURES = ["lpc", "lsf", "mfcc", "pcbf", "pp", "comb", "lda"]
SPLITS = ["validation", "test"]
STATES = [5, 8, 12, 16, 24, 36, 48, 64]


def load(path):
    with open(path) as f:
        rows = [r for r in csv.DictReader(f) if not r.get("error")]  # a failed configuration's row has no scores
    groups = collections.defaultdict(list)  # configuration without seed → rows
    for r in rows:
        key = (r["speaker"], r["method"], r["features"], r["context"] == "1", int(r["states"]), int(r["mixtures"]), r["covariance"])
        groups[key].append(r)
    return groups


class Study:
    def __init__(self, path):
        self.groups = load(path)
        self.speakers = sorted({k[0] for k in self.groups})
        first = next(iter(self.groups.values()))[0]
        self.articulators = [c[3:-len("_validation")] for c in first if c.startswith("cc_") and c.endswith("_validation")
                             and not c.startswith("cc_mean") and not c.startswith("cc_sentence")]

    def rows(self, speaker, method, features, context=True, states=24, mixtures=1, cov="full"):
        return self.groups.get((speaker, method, features, context, states, mixtures, cov), [])

    def value(self, column, *config, **kw):
        """Seed mean of a column, or None when the configuration was not run."""
        rs = self.rows(*config, **kw)
        return statistics.fmean(float(r[column]) for r in rs) if rs else None

    def spread(self, column, *config, **kw):
        rs = self.rows(*config, **kw)
        return statistics.pstdev(float(r[column]) for r in rs) if len(rs) > 1 else 0.0

    def seeds(self, *config, **kw):
        return len(self.rows(*config, **kw))

    def best_n(self, speaker, method, features, states=STATES, **kw):
        """N among `states` with the highest validation mean CC (seed mean)."""
        scored = [(self.value("cc_mean_validation", speaker, method, features, states=n, **kw), n) for n in states]
        scored = [(v, n) for v, n in scored if v is not None]
        return max(scored)[1] if scored else None


def fmt(v, digits=3):
    return "—" if v is None else f"{v:.{digits}f}"


def best_config(study, speaker, method):
    """(validation mean CC, features, N) of the method's best configuration on validation over Table I's grid."""
    scored = []
    for f in FEATURES:
        n = study.best_n(speaker, method, f)
        if n is not None:
            scored.append((study.value("cc_mean_validation", speaker, method, f, states=n), f, n))
    return max(scored) if scored else None


def table1(study, out):
    methods = [m for m in METHODS if any(study.rows(s, m, "lda", states=n) for s in study.speakers for n in STATES)]
    lines = ["# Table I on STEM-E2VA", "",
             "CC (pooled over the split's frames; mean over the seeds) of the paper's three mappers and the two trajectory",
             "mappers beyond it (LMS-MLPG, HMMI-MLPG: SPEC 1.5) for each feature set,",
             "one full-covariance Gaussian per state, ±5-frame context, N chosen per (speaker, method, feature set)",
             "as the best mean validation CC among N ∈ {5, 8, 12, 16, 24, 36, 48, 64}. Bold: best in its column.",
             "Regenerate: `results/study/table1.sh`.", ""]
    # Each method at its validation-chosen configuration (feature set and N), and the paper's best method so chosen.
    lines += ["## Each method at its best configuration (chosen on validation)", "",
              "| speaker | method | features | N | validation mean CC | test mean CC | test MH | test MW |", "|---|---|---|---|---|---|---|---|"]
    for speaker in study.speakers:
        chosen = {}
        for m in methods:
            b = best_config(study, speaker, m)
            if b is None:
                continue
            chosen[m] = b
            _, f, n = b
            test = study.value("cc_mean_test", speaker, m, f, states=n)
            arts = [study.value(f"cc_{a}_test", speaker, m, f, states=n) for a in study.articulators]
            lines.append(f"| {speaker} | {METHOD_NAMES[m]} | {f.upper()} | {n} | {fmt(b[0])} | {fmt(test)} | " + " | ".join(fmt(v) for v in arts) + " |")
        paper = max((chosen[m], m) for m in PAPER_METHODS if m in chosen)
        ours = [(chosen[m], m) for m in ("lms-mlpg", "hmmi-mlpg") if m in chosen]
        if ours:
            ours = max(ours)
            t_paper = study.value("cc_mean_test", speaker, paper[1], paper[0][1], states=paper[0][2])
            t_ours = study.value("cc_mean_test", speaker, ours[1], ours[0][1], states=ours[0][2])
            lines.append(f"| {speaker} | **{METHOD_NAMES[ours[1]]} − paper's best ({METHOD_NAMES[paper[1]]}), both chosen on validation** | | | "
                         f"{ours[0][0] - paper[0][0]:+.3f} | **{t_ours - t_paper:+.3f}** | | |")
    lines.append("")
    for speaker in study.speakers:
        for split in SPLITS:
            header = ("| features | " + " | ".join(f"{METHOD_NAMES[m]} {a}" for m in methods for a in study.articulators) +
                      f" | N ({', '.join(METHOD_NAMES[m] for m in methods)}) |")
            lines += [f"## {speaker}, {split}", "", header, "|" + "---|" * (2 + len(methods) * len(study.articulators))]
            cells = {}
            for f in FEATURES:
                for m in methods:
                    n = study.best_n(speaker, m, f)
                    for a in study.articulators:
                        cells[(f, m, a)] = study.value(f"cc_{a}_{split}", speaker, m, f, states=n) if n else None
            best = {}
            for m in methods:
                for a in study.articulators:
                    vals = [cells[(f, m, a)] for f in FEATURES if cells[(f, m, a)] is not None]
                    best[(m, a)] = max(vals) if vals else None
            for f in FEATURES:
                row = []
                for m in methods:
                    for a in study.articulators:
                        v = cells[(f, m, a)]
                        row.append(f"**{fmt(v)}**" if v is not None and v == best[(m, a)] else fmt(v))
                ns = ", ".join(str(study.best_n(speaker, m, f)) for m in methods)
                lines.append(f"| {f.upper()} | " + " | ".join(row) + f" | {ns} |")
            lines.append("")
    seeds = {study.seeds(s, "hmmi", "lda") for s in study.speakers}
    lines.append(f"Seeds per configuration: {', '.join(map(str, sorted(seeds)))}.")
    write(out, "table1.md", lines)


def plot_lines(path, panels, ylabel="mean CC (MH, MW)"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
    for ax, (title, xlabel, series) in zip(axes[0], panels):
        for label, xs, ys in series:
            pts = [(x, y) for x, y in zip(xs, ys) if y is not None]
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, label=label)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig2(study, out):
    lines = ["# Fig. 2 on STEM-E2VA: context and covariance structure", "",
             "Mean CC of MH and MW (pooled; mean over seeds), LDA features, M = 1. Regenerate: `results/study/fig2.sh`.", ""]
    for speaker in study.speakers:
        panels = []
        for split in SPLITS:
            series = []
            for m in METHODS:
                for ctx in (True, False):
                    series.append((f"{METHOD_NAMES[m]} {'context' if ctx else 'no context'}", STATES,
                                   [study.value(f"cc_mean_{split}", speaker, m, "lda", ctx, n) for n in STATES]))
            panels.append((f"{speaker} {split}: context", "N", series))
        for split in SPLITS:
            series = []
            for m in METHODS:
                for cov in ("full", "diag"):
                    series.append((f"{METHOD_NAMES[m]} {cov}", STATES,
                                   [study.value(f"cc_mean_{split}", speaker, m, "lda", True, n, cov=cov) for n in STATES]))
            panels.append((f"{speaker} {split}: covariance", "N", series))
        plot_lines(os.path.join(out, f"fig2_{speaker}.png"), panels)
        lines += [f"## {speaker}", "", f"![Fig. 2 {speaker}](fig2_{speaker}.png)", "",
                  "| method | split | N | context | no context | gain | full | diag | gain |", "|---|---|---|---|---|---|---|---|---|"]
        for m in METHODS:
            for split in SPLITS:
                for n in (study.best_n(speaker, m, "lda"), 24):
                    c = study.value(f"cc_mean_{split}", speaker, m, "lda", True, n)
                    nc = study.value(f"cc_mean_{split}", speaker, m, "lda", False, n)
                    d = study.value(f"cc_mean_{split}", speaker, m, "lda", True, n, cov="diag")
                    lines.append(f"| {METHOD_NAMES[m]} | {split} | {n} | {fmt(c)} | {fmt(nc)} | {gain(c, nc)} | {fmt(c)} | {fmt(d)} | {gain(c, d)} |")
        lines.append("")
        lines += ["Averaged over the eight N and the three methods:", ""]
        for split in SPLITS:
            ctx = [gain_value(study.value(f"cc_mean_{split}", speaker, m, "lda", True, n), study.value(f"cc_mean_{split}", speaker, m, "lda", False, n)) for m in METHODS for n in STATES]
            cov = [gain_value(study.value(f"cc_mean_{split}", speaker, m, "lda", True, n), study.value(f"cc_mean_{split}", speaker, m, "lda", True, n, cov="diag")) for m in METHODS for n in STATES]
            lines.append(f"- {split}: context {pct(ctx)}, full covariance {pct(cov)} (relative change of the mean CC)")
        lines.append("")
    write(out, "fig2.md", lines)


def gain_value(a, b):
    return None if a is None or b is None or b == 0 else (a - b) / abs(b)


def gain(a, b):
    g = gain_value(a, b)
    return "—" if g is None else f"{100 * g:+.1f}%"


def pct(values):
    values = [v for v in values if v is not None]
    return "—" if not values else f"{100 * statistics.fmean(values):+.1f}% (range {100 * min(values):+.1f}% … {100 * max(values):+.1f}%)"


def fig3(study, out):
    lines = ["# Fig. 3 on STEM-E2VA: feature sets, states, mixtures, methods", "",
             "Mean CC of MH and MW (pooled; mean over seeds), full covariance, ±5-frame context. "
             "Regenerate: `results/study/fig3.sh`.", ""]
    mixtures = [1, 2, 3, 4, 5, 6]
    for speaker in study.speakers:
        panels_a = [(f"{speaker} {split}: HMMI per feature set", "N",
                     [(f.upper(), STATES, [study.value(f"cc_mean_{split}", speaker, "hmmi", f, states=n) for n in STATES]) for f in FEATURES])
                    for split in SPLITS]
        panels_c = [(f"{speaker} {split}: HMMI/LDA vs M", "M",
                     [(f"N = {n}", mixtures, [study.value(f"cc_mean_{split}", speaker, "hmmi", "lda", states=n, mixtures=k) for k in mixtures])
                      for n in (5, 8, 24, 36)]) for split in SPLITS]
        panels_e = [(f"{speaker} {split}: methods (LDA)", "N",
                     [(METHOD_NAMES[m], STATES, [study.value(f"cc_mean_{split}", speaker, m, "lda", states=n) for n in STATES]) for m in METHODS])
                    for split in SPLITS]
        plot_lines(os.path.join(out, f"fig3_{speaker}.png"), panels_a + panels_c + panels_e)
        lines += [f"## {speaker}", "", f"![Fig. 3 {speaker}](fig3_{speaker}.png)", ""]
        for split in SPLITS:
            lines += [f"### (a, b) HMMI per feature set, {split}", "", "| features | " + " | ".join(f"N={n}" for n in STATES) + " |",
                      "|---|" + "---|" * len(STATES)]
            for f in FEATURES:
                lines.append(f"| {f.upper()} | " + " | ".join(fmt(study.value(f"cc_mean_{split}", speaker, "hmmi", f, states=n)) for n in STATES) + " |")
            lines.append("")
        for split in SPLITS:
            lines += [f"### (c, d) HMMI/LDA vs mixtures, {split}", "", "| N | " + " | ".join(f"M={k}" for k in mixtures) + " | best − worst |",
                      "|---|" + "---|" * (len(mixtures) + 1)]
            for n in (5, 8, 24, 36):
                vals = [study.value(f"cc_mean_{split}", speaker, "hmmi", "lda", states=n, mixtures=k) for k in mixtures]
                present = [v for v in vals if v is not None]
                lines.append(f"| {n} | " + " | ".join(fmt(v) for v in vals) + f" | {fmt(max(present) - min(present) if present else None)} |")
            lines.append("")
        for split in SPLITS:
            lines += [f"### (e, f) methods with LDA, {split}", "", "| method | " + " | ".join(f"N={n}" for n in STATES) + " |",
                      "|---|" + "---|" * len(STATES)]
            for m in METHODS:
                lines.append(f"| {METHOD_NAMES[m]} | " + " | ".join(
                    f"{fmt(study.value(f'cc_mean_{split}', speaker, m, 'lda', states=n))}±{fmt(study.spread(f'cc_mean_{split}', speaker, m, 'lda', states=n), 2)}"
                    for n in STATES) + " |")
            lines.append("")
        lines.append("± is the standard deviation over the seeds.")
        lines.append("")
    write(out, "fig3.md", lines)


def fig4(study, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    folder = os.path.join(out, "fig4")
    ids = sorted({f.split(".")[0] for f in os.listdir(folder) if f.endswith(".predicted.csv")})
    fig, axes = plt.subplots(len(ids), 2, figsize=(11, 2.4 * len(ids)), squeeze=False)
    lines = ["# Fig. 4 on STEM-E2VA: predicted vs measured trajectories", "",
             "HMMI, LDA, N chosen on validation (Table I), seed 0; predictions smoothed by the 3-frame mean filter",
             "as in the paper. NE03 is a validation sentence, MJ14 a test sentence. Regenerate: `results/study/fig4.sh`.", "",
             "![Fig. 4](fig4.png)", "", "| utterance | CC MH | CC MW |", "|---|---|---|"]
    for row, uid in enumerate(ids):
        # Trajectories from `avmap synth --mean-filter` and `avmap features --set articulators`; the CCs are
        # what `avmap eval --mean-filter` computed for the utterance.
        pred = read_columns(os.path.join(folder, f"{uid}.predicted.csv"))
        meas = read_columns(os.path.join(folder, f"{uid}.measured.csv"))
        scores = read_rows(os.path.join(folder, f"{uid}.eval.csv"))[uid]
        ccs = []
        for col, a in enumerate(("MH", "MW")):
            t = min(len(pred[a]), len(meas[a]))
            p, m = pred[a][:t], meas[a][:t]
            ax = axes[row][col]
            time = [k / 60.0 for k in range(t)]
            ax.plot(time, m, lw=2.2, color="tab:blue", label="measured")
            ax.plot(time, p, lw=0.9, color="tab:red", label="predicted")
            c = float(scores[f"cc_{a}"])
            ccs.append(c)
            ax.set_title(f"{uid} {a} (CC {c:.2f})", fontsize=9)
            ax.set_xlabel("s")
            ax.set_ylabel("mm")
            ax.legend(fontsize=7)
        lines.append(f"| {uid} | {ccs[0]:.3f} | {ccs[1]:.3f} |")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig4.png"), dpi=100)
    write(out, "fig4.md", lines)


def read_columns(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in rows[0]}


def read_rows(path):
    """An `avmap eval` CSV: utterance (or pooled, sentence_mean) → its row."""
    with open(path) as f:
        return {r["utterance"]: r for r in csv.DictReader(f)}


def summary(study, out):
    """The small study of scripts/run.sh: one table on stdout."""
    features = sorted({k[2] for k in study.groups}, key=FEATURES.index)
    states = sorted({k[4] for k in study.groups})
    print(f"STEM-E2VA, pooled CC (MH, MW) per speaker; N chosen on validation among {states}")
    print(f"{'speaker':8s} {'method':8s} {'features':8s} {'N':>3s}  " + "  ".join(f"{s + ' ' + a:>14s}" for s in SPLITS for a in study.articulators))
    for speaker in study.speakers:
        for m in METHODS:
            for f in features:
                n = study.best_n(speaker, m, f, states)
                if n is None:
                    continue
                vals = [study.value(f"cc_{a}_{s}", speaker, m, f, states=n) for s in SPLITS for a in study.articulators]
                print(f"{speaker:8s} {METHOD_NAMES[m]:8s} {f.upper():8s} {n:3d}  " + "  ".join(f"{fmt(v):>14s}" for v in vals))


def write(out, name, lines):
    path = os.path.join(out, name)
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(path + ".tmp", path)
    print(f"report: wrote {path}")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("sweep")
    p.add_argument("out")
    p.add_argument("what", choices=["table1", "fig2", "fig3", "fig4", "summary", "best-n", "best-config"])
    p.add_argument("--speaker")
    p.add_argument("--method")
    p.add_argument("--features")
    a = p.parse_args()
    study = Study(a.sweep)
    if a.what == "best-n":
        n = study.best_n(a.speaker, a.method, a.features)
        if n is None:
            sys.exit(f"report: no {a.method}/{a.features} rows for {a.speaker} in {a.sweep}")
        print(n)
        return
    if a.what == "best-config":  # the feature set and N Table I chooses for the method on validation
        b = best_config(study, a.speaker, a.method)
        if b is None:
            sys.exit(f"report: no {a.method} rows for {a.speaker} in {a.sweep}")
        print(b[1], b[2])
        return
    {"table1": table1, "fig2": fig2, "fig3": fig3, "fig4": fig4, "summary": summary}[a.what](study, a.out)


if __name__ == "__main__":
    main()
