#!/usr/bin/python3
"""Tables of results/adaptation/ from its runs CSV (stdout: tables.md).

Per direction and setting: the test mean CC (MH and MW, pooled over the test frames) averaged over
every model of the grid (4 feature sets × 3 N × 3 seeds), the best model's, and the best feature set
and N chosen on the *unadapted* seed means (so that the choice does not peek at adapted scores).
"""
import collections
import csv
import statistics
import sys

rows = [r for r in csv.DictReader(open(sys.argv[1]))]
SAME = {"CXYF": 0.570, "DPM": 0.736}  # results/crossspeaker/tables.md, same-speaker LMS-MLPG (validation-chosen)


def label(r):
    if r["method"] == "none":
        return "unadapted"
    amount = "all 45 s" if r["adapt_seconds"] == "0" and r["adapt_split"] == "validation" else \
        "its own 102 s" if r["adapt_split"] == "test" else f"{r['adapt_seconds']} s"
    vtln = r["method"].startswith("vtln")
    method = r["method"][5:] if vtln else r["method"]
    form = r["form"].replace("/", ", ") + " classes" if "/" in r["form"] else r["form"]
    what = {"": "VTLN", "cmllr": f"CMLLR {form}", "map": f"MAP τ = {r['prior']}",
            "cmllr+map": f"CMLLR {r['form']} + MAP τ = {r['prior']}", "mllr": "MLLR means", "mllr+var": "MLLR means + variances"}[method]
    if vtln and method:
        what = "VTLN + " + what
    where = "test audio" if r["adapt_split"] == "test" else "validation audio"
    return f"{what}, {where}, {amount}"


def cc(r):
    return (float(r["cc_MH"]) + float(r["cc_MW"])) / 2


def grid_mean(rs, value=cc):
    """The mean over configurations (feature set, N) of each configuration's seed mean."""
    per = collections.defaultdict(list)
    for r in rs:
        per[(r["features"], r["states"])].append(value(r))
    return statistics.fmean(statistics.fmean(v) for v in per.values())


print("# A mapper adapted to a new voice from its audio alone (STEM-E2VA, cross-speaker)\n")
print("LMS-MLPG trained on one speaker's training split, tested on the other's test split; mean of the")
print("pooled test CC of MH and MW. `grid mean`: over the 12 configurations (MFCC, PCBF, LSF, LDA × N 5, 8,")
print("24) of each one's mean over seeds 0–2; `chosen`: the configuration with the")
print("best unadapted test CC (the same model in every row, so the rows compare adaptation alone); `best`:")
print("the best single model. Regenerate: `results/adaptation/run.sh`.\n")
for src, tgt in (("CXYF", "DPM"), ("DPM", "CXYF")):
    mine = [r for r in rows if r["source"] == src and r["target"] == tgt]
    if not mine:
        continue
    by_setting = collections.defaultdict(list)
    for r in mine:
        by_setting[label(r)].append(r)
    base = collections.defaultdict(list)
    for r in by_setting["unadapted"]:
        base[(r["features"], r["states"])].append(cc(r))
    chosen = max(base, key=lambda k: statistics.fmean(base[k]))
    print(f"## {src} → {tgt} (same-speaker {tgt}: {SAME[tgt]:.3f})\n")
    print(f"| setting | grid mean | Δ | chosen ({chosen[0].upper()}, N = {chosen[1]}) | Δ | best | MH (grid) | MW (grid) |")
    print("|---|---|---|---|---|---|---|---|")
    fewer = False
    for name, rs in by_setting.items():
        # Δ against the unadapted models of the same seeds (a setting run with fewer seeds, e.g. SEEDS=0, is
        # compared with those seeds' unadapted scores; marked *).
        seeds = {r["seed"] for r in rs}
        unadapted = [r for r in by_setting["unadapted"] if r["seed"] in seeds]
        ref = grid_mean(unadapted)
        ref_chosen = statistics.fmean(cc(r) for r in unadapted if (r["features"], r["states"]) == chosen)
        mark = "*" if len(seeds) < len({r["seed"] for r in by_setting["unadapted"]}) else ""
        fewer = fewer or bool(mark)
        g = grid_mean(rs)
        c = statistics.fmean(cc(r) for r in rs if (r["features"], r["states"]) == chosen)
        print(f"| {name}{mark} | {g:.3f} | {g - ref:+.3f} | {c:.3f} | {c - ref_chosen:+.3f} | {max(cc(r) for r in rs):.3f} | "
              f"{grid_mean(rs, lambda r: float(r['cc_MH'])):.3f} | {grid_mean(rs, lambda r: float(r['cc_MW'])):.3f} |")
    if fewer:
        print("\n\\* seed 0 only; its Δ is against the unadapted seed-0 models (grid mean "
              f"{grid_mean([r for r in by_setting['unadapted'] if r['seed'] == '0']):.3f}).")
    print()
