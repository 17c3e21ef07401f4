"""Print the README speed tables from the JSON that bench_astar.py and bench_replan.py write.

python benchmarks/bench_astar.py --sizes 20 100 500 1000 --repeats 7 --json docs/bench/astar.json
python benchmarks/bench_replan.py --repeats 11 --json docs/bench/replan.json
python benchmarks/readme_tables.py
"""

from __future__ import annotations

import json
from pathlib import Path

d = json.loads(Path("docs/bench/astar.json").read_text())
rows = d["rows"]
by = {}
for r in rows:
    by[(r["grid"], r["n"], r["method"])] = r
m = d["machine"]
print(
    f"Machine: {m.get('cpu', m['processor'])}, {m['cpus']} cores, CPython {m['python']}, "
    f"numpy {m['numpy']}, numba {m.get('numba', '?')}"
)
print()
out = [
    "| grid | n² | ours (ms) | expansions | ns/exp | pyastar2d | skimage MCP | scipy csgraph | networkx | 8-nbr ns/exp (× 4-nbr) |",
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
]


def cell(g, n, m):
    r = by.get((g, n, m))
    if r is None or r.get("median_ms") is None:
        return "–"
    return f"{r['median_ms']:.3g} ({r['ours_over_this']:.2f}×)"


for g in ("box", "random"):
    for n in (20, 100, 500, 1000):
        o = by[(g, n, "narrowspace")]
        e = by.get((g, n, "narrowspace 8-nbr"))
        e8 = (
            "–"
            if e is None or e.get("ns_per_expansion") is None
            else f"{e['ns_per_expansion']:.0f} ({e['ns_per_expansion'] / o['ns_per_expansion']:.2f}×)"
        )
        out.append(
            f"| {g} | {n} | {o['median_ms']:.3g} | {o['expansions']:,} | {o['ns_per_expansion']:.0f} | "
            + " | ".join(
                cell(g, n, m) for m in ("pyastar2d", "skimage MCP", "scipy csgraph", "networkx")
            )
            + f" | {e8} |"
        )
print("\n".join(out))
print()
r = json.loads(Path("docs/bench/replan.json").read_text())
rows = r if isinstance(r, list) else r["replan"]
print(
    "| grid | path cells | weight change, same cells (target) | weight change, motion redone | start-only (target) | start-only + trajectory | publish to the browser (target) | first plan at a new size |"
)
print("|---|---:|---:|---:|---:|---:|---:|---:|")
tgt = {20: "2", 200: "25", 1000: "300"}
for x in rows:
    n = x["n"]
    pub = f"{x['publish_ms']:.1f}" + (" (≤ 50)" if n == 1000 else "")
    print(
        f"| {n}² | {x['path_cells']} | {x['weight_change_ms']:.2f} ms (≤ {tgt[n]}) | {x['weight_change_new_motion_ms']:.2f} ms | {x['start_only_ms']:.2f} ms (≤ 1) | {x['start_only_trajectory_ms'] + x['start_only_ms']:.2f} ms | {pub} ms | {x['first_plan_ms']:.0f} ms |"
    )

if isinstance(r, dict) and r.get("new_size"):
    print()
    print(
        "| grid | first plan at a new size (target) | feasibility map | brute-force map | ratio |"
    )
    print("|---|---:|---:|---:|---:|")
    for x in r["new_size"]:
        t = {400: " (≤ 80)", 1000: " (≤ 300)"}.get(x["n"], "")
        print(
            f"| {x['n']}² | {x['new_size_plan_ms']:.0f} ms{t} | {x['map_ms']:.1f} ms | {x['brute_map_ms']:.1f} ms | {x['brute_over_map']:.1f}× |"
        )

start = Path("docs/bench/startup.json")
if start.exists():
    s = json.loads(start.read_text())
    print()
    print("| start-up | cold (fresh numba cache) | warm | target (cold, warm) |")
    print("|---|---:|---:|---|")

    def fmt(k: str) -> str:
        v = s[k]
        return f"{v['median_s']:.2f} s ({v['min_s']:.2f}–{v['max_s']:.2f})"

    print(f"| `narrowspace plan` | {fmt('plan_cold')} | {fmt('plan_warm')} | ≤ 6 s, ≤ 1 s |")
    print(
        f"| `serve`: the page answers | {fmt('serve_page_cold')} | {fmt('serve_page_warm')} | ≤ 3 s, – |"
    )
    print(
        f"| `serve`: the first plan on the page | {fmt('serve_first_plan_cold')} | "
        f"{fmt('serve_first_plan_warm')} | ≤ 8 s, – |"
    )

browser = Path("docs/bench/browser.json")
if browser.exists():
    print()
    print(
        "| grid | arm | key press → Result panel, median (target) | p95 | the server has it "
        "| published | arrived in the page |"
    )
    print("|---|---|---:|---:|---:|---:|---:|")
    for x in json.loads(browser.read_text()):
        t = {20: " (≤ 150)", 200: " (≤ 250)"}.get(x["n"], "")
        arm = "playing" if x["playing"] else "resting"
        print(
            f"| {x['n']}² | {arm} | {x['median_ms']:.0f} ms{t} | {x['p95_ms']:.0f} ms "
            f"| {x['server_ms']:.0f} ms | {x['published_ms']:.0f} ms | {x['arrived_ms']:.0f} ms |"
        )
