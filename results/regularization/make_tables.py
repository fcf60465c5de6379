"""results/regularization/tables.md from the sweep: mean CC (MH, MW) against N per regulariser, validation and test."""
import csv
import sys
from collections import defaultdict

rows = list(csv.DictReader(open(sys.argv[1])))
by = defaultdict(dict)  # (speaker, features, method, covariance) -> N -> row
for r in rows:
    if r.get("error"):
        continue
    by[(r["speaker"], r["features"], r["method"], r["covariance"])][int(r["states"])] = r
states = sorted({int(r["states"]) for r in rows})
for speaker, features, method in sorted({k[:3] for k in by}, key=lambda k: (k[0], k[1], k[2] != "lms")):
    if True:
        specs = sorted(c for s, f, m, c in by if (s, f, m) == (speaker, features, method))
        print(f"\n## {speaker}, {features}, {method}: mean CC of MH and MW, validation / test\n")
        print("| covariance | " + " | ".join(f"N = {n}" for n in states) + " | mean validation | test N=48 − N=5 |")
        print("|---|" + "---|" * (len(states) + 2))
        best, best_val = None, -1.0
        for c in specs:
            cells, vals = [], []
            for n in states:
                r = by[(speaker, features, method, c)].get(n)
                if r is None:
                    cells.append("")
                    continue
                v, t = float(r["cc_mean_validation"]), float(r["cc_mean_test"])
                vals.append(v)
                cells.append(f"{v:.3f} / {t:.3f}")
            mean_val = sum(vals) / len(vals) if vals else float("nan")
            rs = by[(speaker, features, method, c)]
            drop = float(rs[48]["cc_mean_test"]) - float(rs[5]["cc_mean_test"]) if 48 in rs and 5 in rs else float("nan")
            print(f"| {c} | " + " | ".join(cells) + f" | {mean_val:.3f} | {drop:+.3f} |")
            if mean_val > best_val:
                best, best_val = c, mean_val
        print(f"\nChosen on validation (best mean over N): **{best}**.")

# One setting for every speaker: the best mean validation CC over speakers and N, and its test CC drop from N = 5 to 48.
print("\n## One regulariser per feature set and method, chosen on validation over both speakers\n")
print("| features | method | chosen | mean validation | test N=48 − N=5 per speaker | vfloor's (the default's) |")
print("|---|---|---|---|---|---|")
speakers = sorted({k[0] for k in by})
for features in sorted({k[1] for k in by}):
    for method in ("lms", "hmmi"):
        specs = sorted({c for s, f, m, c in by if (f, m) == (features, method)})
        def mean_validation(c):
            vals = [float(r["cc_mean_validation"]) for s in speakers for r in by[(s, features, method, c)].values()]
            return sum(vals) / len(vals)
        def drops(c):
            out = []
            for s in speakers:
                rs = by[(s, features, method, c)]
                out.append(f"{s} {float(rs[48]['cc_mean_test']) - float(rs[5]['cc_mean_test']):+.3f}" if 48 in rs and 5 in rs else f"{s} –")
            return ", ".join(out)
        best = max(specs, key=mean_validation)
        print(f"| {features} | {method} | {best} | {mean_validation(best):.3f} | {drops(best)} | {mean_validation('full'):.3f}; {drops('full')} |")
