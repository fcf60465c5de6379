"""results/python/table.md from runs.jsonl (bench/python/head_to_head.py)."""
import json
import sys

rows = [json.loads(line) for line in open(sys.argv[1])]
cores = rows[0]["cores"]
print(f"| d | library | threads | s / iteration | × avmap (1 thread) | final log-likelihood | relative to avmap's |")
print("|---|---|---|---|---|---|---|")
for d in sorted({r["d"] for r in rows}):
    here = [r for r in rows if r["d"] == d]
    base = next(r for r in here if r["library"] == "avmap" and r["threads"] == 1)
    for r in here:
        threads = r["threads"] or cores
        if r["library"] == "hmmlearn" and r["threads"] == 0:
            threads = f"{cores} (BLAS)"
        ratio = r["seconds_per_iteration"] / base["seconds_per_iteration"]
        diff = abs(r["final_log_likelihood"] - base["final_log_likelihood"]) / abs(base["final_log_likelihood"])
        print(f"| {d} | {r['library']} | {threads} | {r['seconds_per_iteration']:.4f} | {ratio:.1f} | {r['final_log_likelihood']:.10e} | {diff:.1e} |")
