"""results/stream/tables.md from run.sh's eval rows and bench_stream's JSON."""
import json
import sys

rows = [json.loads(line) for line in open(sys.argv[1])]
bench = json.load(open(sys.argv[2]))["benchmarks"]


def label(r):
    s = r.get("stream")
    if not s:
        return "offline"
    return f"lag {s['lag_frames']}, pitch {s['pitch_lookahead_frames']}"


print("## CC / NMSE on the test split (pooled over its frames), LDA, N = 24, M = 1\n")
print("| speaker | method | synthesis | MH CC | MH NMSE | MW CC | MW NMSE |")
print("|---|---|---|---|---|---|---|")
for r in rows:
    a = r["articulators"]
    print(f"| {r['speaker']} | {r['method']} | {label(r)} | {a['MH']['cc']:.4f} | {a['MH']['nmse']:.4f} | "
          f"{a['MW']['cc']:.4f} | {a['MW']['nmse']:.4f} |")

print("\n## bench_stream: real-time factor on one thread (median of 5) and algorithmic latency\n")
print("| benchmark | real-time factor | latency (ms) | HMMI iterations per window |")
print("|---|---|---|---|")
for b in bench:
    if b.get("aggregate_name") != "median":
        continue
    name = b["run_name"].replace("/real_time", "")
    rtf = b.get("real_time_factor", 0)
    lat = b.get("latency_ms")
    it = b.get("hmmi_iterations_per_window")
    print(f"| {name} | {rtf:.0f}x | {'' if lat is None else f'{lat:.0f}'} | {'' if it is None else f'{it:.2f}'} |")
