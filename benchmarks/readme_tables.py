"""Write docs/speed.md and the README's speed summary from the JSON the benchmarks write.

    python benchmarks/bench_astar.py --sizes 20 100 500 1000 --repeats 9 --json docs/bench/astar.json
    python benchmarks/bench_replan.py --repeats 11 --json docs/bench/replan.json
    python benchmarks/bench_editor.py --json docs/bench/editor.json
    python benchmarks/bench_certify.py --json docs/bench/certify.json
    python benchmarks/bench_startup.py --runs 3 --json docs/bench/startup.json
    python benchmarks/bench_browser.py --presses 15 --json docs/bench/browser.json
    python benchmarks/readme_tables.py            # rewrite docs/speed.md and the README summary
    python benchmarks/readme_tables.py --check    # exit 1 if either is out of date

Every figure in docs/speed.md and in the README's summary comes from docs/bench/*.json,
so a new benchmark run changes the documents by rerunning this script, never by hand.
The targets are the project's, written here once.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "docs" / "bench"
SPEED_MD = ROOT / "docs" / "speed.md"
README = ROOT / "README.md"
# The README's summary sits between these two lines, which this script keeps.
SUMMARY_BEGIN = (
    "<!-- speed summary: written by benchmarks/readme_tables.py from docs/bench/*.json -->"
)
SUMMARY_END = "<!-- end of speed summary -->"

PEERS = ("pyastar2d", "skimage MCP", "scipy csgraph", "networkx")


def loaded_note() -> str:
    """What the machine was doing meanwhile: the load average each benchmark that
    records it saw (on 2 cores, above ~1.5 other jobs share them and every absolute
    figure of that run grows; compare within a table, not across them)."""
    seen = []
    for name in ("startup.json", "editor.json", "replan.json"):
        d = _load(name)
        la = d.get("load_avg") if isinstance(d, dict) else None
        if la is not None:
            seen.append(f"`{name}` {la['start']:.1f}–{la['end']:.1f}")
    if not seen:
        return ""
    return (
        "\nThe 1-minute load average while the start-up, editing and new-grid-size figures\n"
        f"were measured: {', '.join(seen)} (start–end of the run). On these 2 cores a load\n"
        "above about 1.5 means other jobs shared them, and every absolute figure of that run\n"
        "grows with it (1.3-4x at a load of 5-13): compare within a table, not across them.\n"
    )


def _load(name: str) -> Any:
    return json.loads((BENCH / name).read_text(encoding="utf-8"))


def _ms(x: float) -> str:
    """Milliseconds as prose quotes them: one decimal below 20 ms, whole above."""
    return f"{x:.1f}" if x < 20 else f"{x:.0f}"


def _span(values: list[float], fmt: str = "{:.2f}") -> str:
    lo, hi = min(values), max(values)
    return (
        fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}–{fmt.format(hi)}"
    )


def _astar_rows(d: dict[str, Any]) -> dict[tuple[str, int, str], dict[str, Any]]:
    return {(r["grid"], r["n"], r["method"]): r for r in d["rows"]}


def astar_table(d: dict[str, Any]) -> list[str]:
    by = _astar_rows(d)

    def peer(g: str, n: int, m: str) -> str:
        r = by.get((g, n, m))
        if r is None or r.get("median_ms") is None:
            return "–"
        return f"{r['median_ms']:.3g} ({r['ours_over_this']:.2f}×)"

    out = [
        "| grid | n² | ours (ms) | expansions | ns/exp | pyastar2d | skimage MCP | scipy csgraph | networkx | 8-nbr ns/exp (× 4-nbr) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for g in ("box", "random"):
        for n in sorted({k[1] for k in by if k[0] == g}):
            o = by[(g, n, "narrowspace")]
            e = by.get((g, n, "narrowspace 8-nbr"))
            e8 = (
                "–"
                if e is None or e.get("ns_per_expansion") is None
                else f"{e['ns_per_expansion']:.0f} ({e['ns_per_expansion'] / o['ns_per_expansion']:.2f}×)"
            )
            out.append(
                f"| {g} | {n} | {o['median_ms']:.3g} | {o['expansions']:,} | {o['ns_per_expansion']:.0f} | "
                + " | ".join(peer(g, n, m) for m in PEERS)
                + f" | {e8} |"
            )
    return out


def _pyastar_ratios(d: dict[str, Any], small: bool) -> list[float]:
    return [
        r["ours_over_this"]
        for r in d["rows"]
        if r["method"] == "pyastar2d"
        and r.get("ours_over_this") is not None
        and ((r["n"] <= 20) if small else (r["n"] >= 100))
    ]


def _eight_over_four(d: dict[str, Any]) -> list[float]:
    by = _astar_rows(d)
    return [
        r["ns_per_expansion"] / by[(g, n, "narrowspace")]["ns_per_expansion"]
        for (g, n, m), r in by.items()
        if m == "narrowspace 8-nbr" and r.get("ns_per_expansion") is not None
    ]


def replan_tables(r: Any) -> list[str]:
    rows = r if isinstance(r, list) else r["replan"]
    tgt = {20: "2", 200: "25", 1000: "300"}
    out = [
        "| grid | path cells | weight change, same cells (target) | weight change, motion redone | start-only (target) | start-only + trajectory | publish to the browser (target) | first plan at a new size |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for x in rows:
        n = x["n"]
        wt = f" (≤ {tgt[n]})" if n in tgt else ""
        pub = f"{x['publish_ms']:.1f}" + (" (≤ 50)" if n == 1000 else "")
        out.append(
            f"| {n}² | {x['path_cells']} | {x['weight_change_ms']:.2f} ms{wt} | {x['weight_change_new_motion_ms']:.2f} ms | {x['start_only_ms']:.2f} ms (≤ 1) | {x['start_only_trajectory_ms'] + x['start_only_ms']:.2f} ms | {pub} ms | {x['first_plan_ms']:.0f} ms |"
        )
    return out


def new_size_table(r: Any) -> list[str]:
    if not (isinstance(r, dict) and r.get("new_size")):
        return []
    out = [
        "| grid | first plan at a new size (target) | feasibility map | brute-force map | ratio |",
        "|---|---:|---:|---:|---:|",
    ]
    for x in r["new_size"]:
        t = {400: " (≤ 80)", 1000: " (≤ 300)"}.get(x["n"], "")
        out.append(
            f"| {x['n']}² | {x['new_size_plan_ms']:.0f} ms{t} | {x['map_ms']:.1f} ms | {x['brute_map_ms']:.1f} ms | {x['brute_over_map']:.1f}× |"
        )
    return out


def _startup_cell(s: dict[str, Any], k: str) -> str:
    v = s.get(k)
    if v is None:  # a --quick run measures `plan` alone
        return "–"
    return f"{v['median_s']:.2f} s ({v['min_s']:.2f}–{v['max_s']:.2f})"


def startup_compiled(s: dict[str, Any]) -> str:
    """When the background compile of a cold run was done, in words."""
    v = s.get("compiled_after_cold_plan")
    return "once compiled" if v is None else f"{v['median_s']:.0f} s"


def startup_table(s: dict[str, Any]) -> list[str]:
    c = lambda k: _startup_cell(s, k)  # noqa: E731
    return [
        "| start-up | cold (fresh numba cache) | warm | target (cold, warm) |",
        "|---|---:|---:|---|",
        f"| `narrowspace plan` | {c('plan_cold')} | {c('plan_warm')} | ≤ 6 s, ≤ 1 s |",
        f"| `narrowspace scenes` | – | {c('scenes_warm')} | –, ≤ 0.3 s |",
        f"| `serve`: the page answers | {c('serve_page_cold')} | {c('serve_page_warm')} | ≤ 3 s, – |",
        f"| `serve`: the first plan on the page | {c('serve_first_plan_cold')} | "
        f"{c('serve_first_plan_warm')} | ≤ 8 s, – |",
    ]


def browser_table(b: list[dict[str, Any]]) -> list[str]:
    out = [
        "| grid | arm | key press → Result panel, median (target) | p95 | the server has it "
        "| published | arrived in the page |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for x in b:
        t = {20: " (≤ 150)", 200: " (≤ 250)"}.get(x["n"], "")
        arm = "playing" if x["playing"] else "resting"
        out.append(
            f"| {x['n']}² | {arm} | {x['median_ms']:.0f} ms{t} | {x['p95_ms']:.0f} ms "
            f"| {x['server_ms']:.0f} ms | {x['published_ms']:.0f} ms | {x['arrived_ms']:.0f} ms |"
        )
    return out


def _reflow(text: str, width: int = 88) -> str:
    """Fill every prose paragraph to ``width``: figures of any length are substituted into
    the template, so its own line breaks cannot be kept. Tables, headings and comments
    stay as they are."""
    blocks = text.strip("\n").split("\n\n")
    out = [
        b
        if b.startswith(("|", "#", "<!--"))
        else textwrap.fill(
            " ".join(b.split()), width=width, break_long_words=False, break_on_hyphens=False
        )
        for b in blocks
    ]
    return "\n\n".join(out) + "\n"


def _machine(d: dict[str, Any]) -> str:
    m = d["machine"]
    return (
        f"{m.get('cpu', m['processor'])}, {m['cpus']} cores, CPython {m['python']}, "
        f"numpy {m['numpy']}, numba {m.get('numba', '?')}"
    )


def speed_md() -> str:
    """The whole of docs/speed.md, from docs/bench/*.json."""
    a, r = _load("astar.json"), _load("replan.json")
    e, c = _load("editor.json"), _load("certify.json")
    s, b = _load("startup.json"), _load("browser.json")
    big, small = _pyastar_ratios(a, small=False), _pyastar_ratios(a, small=True)
    moves = {(m["scene"], m["n"]): m for m in e["move"]}
    crow = {x["n"]: x for x in c["rows"]}
    text = f"""# Speed

<!-- Written by benchmarks/readme_tables.py from docs/bench/*.json: rerun it, do not edit. -->

Measured on this project's CI machine ({_machine(a)}), medians of alternating runs in
one process (`pip install ".[bench]"` for the peers). Every table below is written by
`python benchmarks/readme_tables.py` from the JSON in `docs/bench/` that the benchmark
named beside it writes; the benchmarks live in `benchmarks/`, never as timed tests.
{loaded_note()}

## A\\* against peer libraries

A\\* search alone, 4-neighbour, the same float64 cost array for every method (ratio =
ours / theirs, below 1 = we are faster), on a VM whose 2 cores are shared with other
work. "box" is the default scene rasterized at n × n with the paper's G; "random" has
25 % blocked cells. Every method returned the same optimal cost (pyastar2d's float32
path re-summed in float64; skimage's start cost subtracted; csgraph and networkx graph
building not timed). The last column is our 8-neighbour search on the same grid, in ns
per expansion and as a multiple of the 4-neighbour figure (the peers' diagonal rules
differ, so it has no peer):

{chr(10).join(astar_table(a))}

(`narrowspace bench --sizes 20 100 500 1000 --repeats 9`, or
`python benchmarks/bench_astar.py ... --json docs/bench/astar.json`.) From 100 × 100 up,
ours takes {_span(big)}× pyastar2d's time on both grids. On 20 × 20 both take a few tens
of microseconds, mostly fixed per-call costs with caches cold from the other methods,
and ours takes {_span(small)}× pyastar2d's; run back to back with warm caches, ours is
slightly faster there too. The open list is a radix heap over the bits of f (see
[the search](how-it-works.md#the-search)), which took the 1000² kernel from 117 to about
80 ns per expansion with the same expansions and paths; an 8-neighbour expansion costs
at most {max(_eight_over_four(a)):.2f} times a 4-neighbour one.

## Replanning in the app

Server side (`python benchmarks/bench_replan.py --repeats 11 --json
docs/bench/replan.json`), every plan as the app first shows it (the 3-D check follows in
the background, timed below): a weight change redoes the cost field and the search (the
feasibility map is cached per geometry); the timed motion is cached by its path, so a
weight change that finds the same cells keeps its motion, and the next column times the
same change with that cache emptied (a weight change that moves the path: IK, the
whole-robot swept check, TOPP-RA). A start-only change follows a cached goal-rooted
cost-to-go and fills in the A\\* metrics after the path is shown; publishing is the real
app drawing the result (heat map and expanded cells downsampled above 200 × 200):

{chr(10).join(replan_tables(r))}

The first plan at a grid size the planner has not seen (the robot loaded, the kernels
compiled) is dominated by the arm feasibility map: IK and whole-robot clearance at every
cell, which the compiled map kernel bounds per column with Lipschitz bounds of each
joint's lever and skips obstacle cells and cells provably clear, with the same result as
checking every cell (a test compares them on random scenes). The closed-form IK of
every cell, both elbow branches, is about 60 % of the map at 1000² (the map with every
cell skipped takes that long). The rest of the plan: one L1 transform per obstacle,
kept per obstacle (no stacked copy), the paper's G built obstacle by obstacle in place,
A\\*, and the trajectory, whose string pulling decides each kept vertex's own sample
once for all its candidates:

{chr(10).join(new_size_table(r))}

## Editing

`python benchmarks/bench_editor.py --json docs/bench/editor.json`: loading and
sectioning the shipped CAD box (five STL parts) takes {_ms(e["load"]["cad_box_load_ms"])} ms
(target 200 ms; the product box's rectangles {_ms(e["load"]["rect_box_load_ms"])} ms). An
obstacle drag redoes only what the move can change (`app/planning/parts.py`,
`update_feasibility_map`): the moved obstacle's section (a mesh moved in the plane is
not sectioned again: its section is cached in its own frame and translated),
rasterization and distance field, and the feasibility map where the moved pieces
decide, on threads started once per process; then the cost field, A\\* and the
trajectory. It replans in
{_ms(moves[("product_box", 20)]["move_total_ms"])} ms at 20² and
{_ms(moves[("product_box", 200)]["move_total_ms"])} ms at 200² on the product box
(targets 15 and 40 ms), {_ms(moves[("cad_box", 40)]["move_total_ms"])} ms at 40² and
{_ms(moves[("cad_box", 200)]["move_total_ms"])} ms at 200² on the CAD box (targets 15 and
40 ms), against a weight change's {_ms(moves[("product_box", 20)]["weight_change_ms"])} and
{_ms(moves[("product_box", 200)]["weight_change_ms"])} ms; what is left is the map's update
(three passes over the moved pieces' pairs) and the new trajectory (its swept checks see
the moved obstacle). A hypothesis test holds the geometry, the map and the plan equal
to a full rebuild on random moves.

## The 3-D check

`python benchmarks/bench_certify.py --json docs/bench/certify.json`: a shown motion's
{_span([float(x["samples"]) for x in c["rows"]], "{:.0f}")} samples and
{_span([float(x["pairs"]) for x in c["rows"]], "{:.0f}")} pairs are answered with at most
{max(x["queries"] for x in c["rows"]):,} coal distance queries instead of the
{_span([float(x["queries_without_bounds"]) for x in c["rows"]], "{:,.0f}")} of all pairs at all
samples; {crow[20]["certify_ms"]:.1f} ms at 20², {crow[200]["certify_ms"]:.1f} ms at 200² (targets 30
and 100 ms).

## Start-up

`python benchmarks/bench_startup.py --runs 3 --json docs/bench/startup.json`; cold = a
fresh numba cache, the first run on a machine:

{chr(10).join(startup_table(s))}

A first run does not wait for numba: `app/tools/kernels.py` starts the compile in a
detached low-priority process and, for a grid of up to 48² cells, runs the kernels'
own Python source meanwhile (`app/jit.py`: the same source, so the same plan, bit for
bit; a test compares them), so the first plan of the built-in box takes a few seconds;
the cache is full {startup_compiled(s)} after a cold `narrowspace plan` started, and
later plans use the compiled kernels. A larger grid on a cold cache waits for the
compile. The app's page answers at once and says "compiling" until the first plan.
Warm, `narrowspace plan` is mostly importing numpy and numba and loading the dozen
kernels a plan calls from the cache (numba's target set-up on the first of them; its
probe for a BLAS, which imported all of `scipy.linalg`, is skipped: no kernel calls
BLAS). `narrowspace scenes` imports nothing numeric (`app/scene/library.py`). The
cache lives beside the sources, or in `~/.cache/numba` for a read-only install, or in a
private temp folder when neither is writable (`app/_numba_cache.py`).

## The browser

In headless Chromium with software rendering (`python benchmarks/bench_browser.py
--presses 15 --json docs/bench/browser.json`): a weight key press until the Result table
in the page has changed, split into when the server's callback ran, when the publish
returned and when its first websocket frame reached the page; the rest is the browser's
own work:

{chr(10).join(browser_table(b))}

The server's part (its callback to the publish returning) is
{_span([x["published_ms"] - x["server_ms"] for x in b], "{:.0f}")} ms; the key press reaches it
{_span([x["server_ms"] for x in b], "{:.0f}")} ms after the press, while the page is still
drawing the slider's own frame. The rest is rendering: without a GPU each frame of this
scene takes about 130 ms (220 ms with shadows, which is why they start off), viser
renders a 250 ms window of frames after any 3-D change, and the panel's update lands
between those frames. A panel-only update reaches the page in about 30 ms. On a machine
with a GPU a frame takes milliseconds.
"""
    return _reflow(text)


def readme_summary() -> str:
    """The README's speed summary (the lines between its two markers)."""
    a, r, s, b = (_load(n) for n in ("astar.json", "replan.json", "startup.json", "browser.json"))
    rows = {x["n"]: x for x in (r if isinstance(r, list) else r["replan"])}
    box = _astar_rows(a)[("box", 1000, "narrowspace")]
    start_only = max(x["start_only_ms"] for x in rows.values())
    text = (
        f"On a 2-core x86_64 VM: our A\\* takes {_span(_pyastar_ratios(a, small=False))}× "
        f"pyastar2d's time from 100² cells up ({box['median_ms']:.3g} ms for "
        f"{box['expansions']:,} expansions at 1000²). In the app a weight change replans in "
        f"{rows[20]['weight_change_ms']:.2f} ms at 20² and {rows[1000]['weight_change_ms']:.2f} ms "
        f"at 1000², and a start-only change in "
        + ("under 1 ms" if start_only < 1 else f"at most {start_only:.2f} ms")
        + f". A first run shows its first plan after {s['serve_first_plan_cold']['median_s']:.2f} s "
        f"(the kernels run as Python while numba compiles them in the background); warm, "
        f"`narrowspace plan` takes {s['plan_warm']['median_s']:.2f} s"
        + (
            f" (measured at a load average of {s['load_avg']['start']:.0f} on its 2 cores)"
            if "load_avg" in s
            else ""
        )
        + ". In "
        f"headless, software-rendered Chromium a key press reaches the Result panel in "
        f"{_span([x['median_ms'] for x in b], '{:.0f}')} ms: the page's frames, not the "
        f"planner. Every table: [docs/speed.md](docs/speed.md)."
    )
    return _reflow(text).rstrip("\n")


def with_summary(readme: str, summary: str) -> str:
    """README text with the block between the markers replaced by ``summary``."""
    head, sep, rest = readme.partition(SUMMARY_BEGIN)
    _, sep2, tail = rest.partition(SUMMARY_END)
    if not sep or not sep2:
        raise SystemExit(f"{README.name}: the speed summary markers are missing")
    return f"{head}{SUMMARY_BEGIN}\n{summary}\n{SUMMARY_END}{tail}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare, write nothing; 1 if stale")
    args = ap.parse_args(argv)
    want = {
        SPEED_MD: speed_md(),
        README: with_summary(README.read_text(encoding="utf-8"), readme_summary()),
    }
    stale = [
        p for p, text in want.items() if not p.exists() or p.read_text(encoding="utf-8") != text
    ]
    if args.check:
        for p in stale:
            print(f"{p.relative_to(ROOT)} is out of date: run python benchmarks/readme_tables.py")
        return 1 if stale else 0
    for p in stale:
        p.write_text(want[p], encoding="utf-8")
        print(f"wrote {p.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
