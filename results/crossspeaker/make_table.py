#!/usr/bin/python3
"""Tables of results/crossspeaker/ from its sweep CSV (stdout: tables.md).

Every cell is the configuration (method, feature set, N) with the best seed-mean validation CC for
that speaker field, reported on test: pooled CC of MH and MW and their mean, and the NMSE of each.
"""
import collections
import csv
import statistics
import sys

NAMES = {"lms": "LMS-HMM", "lms-mlpg": "LMS-MLPG"}
SPEAKERS = ["CXYF", "DPM"]


def load(path):
    groups = collections.defaultdict(list)
    for r in csv.DictReader(open(path)):
        if r.get("error"):
            continue
        groups[(r["speaker"], r["method"], r["features"], int(r["states"]))].append(r)
    return groups


def mean(rows, column):
    return statistics.fmean(float(r[column]) for r in rows)


def best(groups, field):
    scored = [(mean(rs, "cc_mean_validation"), k) for k, rs in groups.items() if k[0] == field]
    if not scored:
        return None
    v, k = max(scored)
    rs = groups[k]
    return {"config": k, "validation": v, "test": mean(rs, "cc_mean_test"), "MH": mean(rs, "cc_MH_test"), "MW": mean(rs, "cc_MW_test"),
            "nmse_MH": mean(rs, "nmse_MH_test"), "nmse_MW": mean(rs, "nmse_MW_test"), "seeds": len(rs)}


def main():
    groups = load(sys.argv[1])
    settings = [
        ("same speaker (Table I's setting)", "{s}"),
        ("same speaker, normalised (the model's statistics of it)", "{s}:speaker"),
        ("other speaker, nothing done", "{o}>{s}"),
        ("other speaker, normalised, nothing known of the target (audio per utterance, training average visual frame)", "{o}:speaker>{s}"),
        ("other speaker, normalised, target's statistics from a neutral recording (its validation split)", "{o}:speaker>{s}@validation"),
        ("pooled CXYF+DPM, nothing done", "CXYF+DPM>{s}"),
        ("pooled CXYF+DPM, normalised (each speaker's statistics)", "CXYF+DPM:speaker>{s}"),
    ]
    out = ["# A mapper on another speaker's voice (STEM-E2VA)", "",
           "Trained on one speaker's training split (or both pooled), tested on a speaker's test split (texts 13–16, all",
           "seven emotions); every cell is the configuration (method ∈ {LMS-HMM, LMS-MLPG}, features ∈ {MFCC, PCBF, LSF,",
           "LDA}, N ∈ {5, …, 36}) with the best validation CC for that setting (validation: the tested speaker's neutral",
           "takes of texts 01–12), seed mean of 3. CC pooled over the test frames; NMSE of the articulators (mm).",
           "Regenerate: `results/crossspeaker/run.sh`.", ""]
    for s in SPEAKERS:
        o = [x for x in SPEAKERS if x != s][0]
        out += [f"## Tested on {s}", "", "| setting | speaker field | chosen (method, features, N) | validation mean CC | test mean CC | MH | MW | NMSE MH | NMSE MW |",
                "|---|---|---|---|---|---|---|---|---|"]
        for label, pattern in settings:
            field = pattern.format(s=s, o=o)
            b = best(groups, field)
            if b is None:
                out.append(f"| {label} | `{field}` | not run | | | | | | |")
                continue
            _, m, f, n = b["config"]
            out.append(f"| {label} | `{field}` | {NAMES.get(m, m)}, {f.upper()}, {n} | {b['validation']:.3f} | **{b['test']:.3f}** | "
                       f"{b['MH']:.3f} | {b['MW']:.3f} | {b['nmse_MH']:.2f} | {b['nmse_MW']:.2f} |")
        out.append("")
    # The goals, from the cells above.
    out += ["## Against the goals", "", "| goal | CXYF | DPM | met |", "|---|---|---|---|"]
    cross = {s: best(groups, f"{[x for x in SPEAKERS if x != s][0]}:speaker>{s}@validation") for s in SPEAKERS}
    blind = {s: best(groups, f"{[x for x in SPEAKERS if x != s][0]}:speaker>{s}") for s in SPEAKERS}
    pooled = {s: best(groups, f"CXYF+DPM:speaker>{s}") for s in SPEAKERS}
    same = {s: best(groups, s) for s in SPEAKERS}
    if all(cross.values()) and all(blind.values()):
        c = [max(cross[s]["test"], blind[s]["test"]) for s in SPEAKERS]
        out.append(f"| cross-speaker test mean CC ≥ 0.5 with normalisation (better of the two target settings) | {c[0]:.3f} | {c[1]:.3f} | "
                   f"{'yes' if min(c) >= 0.5 else 'no'} |")
    if all(pooled.values()) and all(same.values()):
        d = [pooled[s]["test"] - same[s]["test"] for s in SPEAKERS]
        out.append(f"| pooled normalised within 0.02 of same-speaker (test mean CC difference) | {d[0]:+.3f} | {d[1]:+.3f} | "
                   f"{'yes' if min(d) >= -0.02 else 'no'} |")
    print("\n".join(out))


if __name__ == "__main__":
    main()
