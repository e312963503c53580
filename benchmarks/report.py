"""Tables of the comparison: per world and contender, and vrmap against D* Lite on the same runs."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from benchmarks.contenders import Record

CPU_GOAL = 3.0
"""Issue 28: b / a planning CPU, the median over the worlds of the ratio of per-world medians."""
P90_SLACK = 1.05
"""Issue 28: a's path / optimum p90 may exceed b's by this factor."""
TAIL_GOAL = 5.0
"""Issue 28: a's decision time p99 / median, every world."""


def _pct(values, q: float) -> float:
    return float(np.percentile(values, q)) if len(values) else math.nan


def _fmt(v: float, digits: int = 2) -> str:
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def _bytes(v: float) -> str:
    if math.isnan(v):
        return "—"
    for unit, scale in (("MB", 1e6), ("kB", 1e3)):
        if v >= scale:
            return f"{v / scale:.1f} {unit}"
    return f"{v:.0f} B"


def _count(v: float) -> str:
    return "—" if math.isnan(v) else f"{v:,.0f}"


def summary_table(records: list[Record], worlds: list[str], contenders: list[str]) -> str:
    """Markdown: one row per world and contender."""
    groups: dict[tuple[str, str], list[Record]] = defaultdict(list)
    for r in records:
        groups[r.world, r.contender].append(r)
    lines = [
        "| world | contender | success | moves (median) | path / optimum median | p90 "
        "| planning CPU s median | p90 | CPU ms / move median | map elements median "
        "| map memory median | max links/node | failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for world in worlds:
        for name in contenders:
            runs = groups.get((world, name), [])
            if not runs:
                continue
            ok = [r for r in runs if r.success]
            ratio = [r.path_m / r.optimum_m for r in ok]
            cpu = [r.cpu_s for r in runs]
            per_move = [1e3 * r.cpu_s / r.moves for r in runs if r.moves]
            links = [r.max_links for r in runs if r.max_links is not None]
            fails = defaultdict(int)
            for r in runs:
                if not r.success:
                    fails[r.status] += 1
            lines.append(
                f"| {world} | {name} | {len(ok)}/{len(runs)} "
                f"| {_fmt(_pct([r.moves for r in ok], 50), 0)} "
                f"| {_fmt(_pct(ratio, 50))} | {_fmt(_pct(ratio, 90))} "
                f"| {_fmt(_pct(cpu, 50), 3)} | {_fmt(_pct(cpu, 90), 3)} "
                f"| {_fmt(_pct(per_move, 50), 1)} "
                f"| {_count(_pct([r.elements for r in runs], 50))} "
                f"| {_bytes(_pct([r.memory_b for r in runs], 50))} "
                f"| {max(links) if links else '—'} "
                f"| {', '.join(f'{k} {v}' for k, v in sorted(fails.items())) or '—'} |")
    return "\n".join(lines)


def paired_table(records: list[Record], worlds: list[str], a: str = "vrmap",
                 b: str = "dstar-lite") -> str:
    """Markdown: contender `a` against `b` on the pairs both reached; ratios are medians of
    per-pair ratios."""
    by = {(r.world, r.pair, r.contender): r for r in records}
    lines = [
        f"| world | pairs both reached | {b} / {a} planning CPU | {b} / {a} map elements "
        f"| {b} / {a} map memory | {a} / {b} path length | {a} success | {b} success |",
        "|---|---|---|---|---|---|---|---|",
    ]
    all_cpu, all_el, all_mem, all_len = [], [], [], []
    wins = {a: 0, b: 0}
    total = 0
    for world in worlds:
        pairs = sorted({r.pair for r in records if r.world == world})
        runs = [(by.get((world, p, a)), by.get((world, p, b))) for p in pairs]
        runs = [(x, y) for x, y in runs if x is not None and y is not None]
        both = [(x, y) for x, y in runs if x.success and y.success]
        cpu = [y.cpu_s / x.cpu_s for x, y in both if x.cpu_s > 0]
        el = [y.elements / x.elements for x, y in both if x.elements]
        mem = [y.memory_b / x.memory_b for x, y in both if x.memory_b]
        length = [x.path_m / y.path_m for x, y in both if y.path_m > 0]
        all_cpu += cpu
        all_el += el
        all_mem += mem
        all_len += length
        wins[a] += sum(x.success for x, _ in runs)
        wins[b] += sum(y.success for _, y in runs)
        total += len(runs)
        lines.append(
            f"| {world} | {len(both)}/{len(runs)} | {_fmt(_pct(cpu, 50), 1)}x "
            f"| {_fmt(_pct(el, 50), 0)}x | {_fmt(_pct(mem, 50), 1)}x "
            f"| {_fmt(_pct(length, 50))} | {sum(x.success for x, _ in runs)}/{len(runs)} "
            f"| {sum(y.success for _, y in runs)}/{len(runs)} |")
    lines.append(
        f"| **all** | {len(all_cpu)} | **{_fmt(_pct(all_cpu, 50), 1)}x** "
        f"| **{_fmt(_pct(all_el, 50), 0)}x** | **{_fmt(_pct(all_mem, 50), 1)}x** "
        f"| **{_fmt(_pct(all_len, 50))}** | {wins[a]}/{total} | {wins[b]}/{total} |")
    cpu, el = _pct(all_cpu, 50), _pct(all_el, 50)
    lines += [
        "",
        f"Goal check over all pairs both reached: planning CPU {b} / {a} = {_fmt(cpu, 1)}x "
        f"(goal >= {CPU_GOAL:g}x: {'met' if cpu >= CPU_GOAL else 'not met'}); map elements "
        f"{_fmt(el, 0)}x "
        f"(goal >= 100x: {'met' if el >= 100 else 'not met'}); success {a} {wins[a]}/{total}, "
        f"{b} {wins[b]}/{total}; path length {a} / {b} = {_fmt(_pct(all_len, 50))} (median).",
    ]
    return "\n".join(lines)


def decision_percentiles(runs: list[Record]) -> tuple[float, float]:
    """Median and p99 of the decision times of all `runs` pooled, ms (NaN if none)."""
    ms = [t for r in runs for t in r.decision_ms]
    return _pct(ms, 50), _pct(ms, 99)


def results_json(records: list[Record], worlds: list[str], contenders: list[str]) -> dict:
    """{"worlds": {world: {contender: {runs, success, path_ratio_median, path_ratio_p90,
    cpu_s_median, map_elements_median, decision_ms_median, decision_ms_p99}}}}; NaN (no
    successful run; no decision times, as for D* Lite and the optimum) as null."""
    def num(v: float):
        return None if math.isnan(v) else v

    out: dict[str, dict] = {}
    for world in worlds:
        out[world] = {}
        for name in contenders:
            runs = [r for r in records if r.world == world and r.contender == name]
            if not runs:
                continue
            ratio = [r.path_m / r.optimum_m for r in runs if r.success]
            p50, p99 = decision_percentiles(runs)
            out[world][name] = {
                "runs": len(runs), "success": sum(r.success for r in runs),
                "path_ratio_median": num(_pct(ratio, 50)), "path_ratio_p90": num(_pct(ratio, 90)),
                "cpu_s_median": num(_pct([r.cpu_s for r in runs], 50)),
                "map_elements_median": num(_pct([r.elements for r in runs], 50)),
                "decision_ms_median": num(p50), "decision_ms_p99": num(p99)}
    return {"worlds": out}


def goal_table(summary: dict, a: str = "vrmap", b: str = "dstar-lite") -> str:
    """Markdown: per world, `a` against the goals of issues 15 and 28 relative to `b`
    (success = runs, path / optimum median <= 1.10 and p90 within P90_SLACK of b's, map
    elements >= 100x below b's, decision p99 <= TAIL_GOAL x its median; planning CPU as a
    ratio of the medians), then the CPU goal: the median over the worlds of that ratio
    >= CPU_GOAL."""
    lines = [f"| world | {a} success | path / optimum median <= 1.10 "
             f"| p90 <= {b}'s (+{100 * (P90_SLACK - 1):.0f} %) | {b} / {a} CPU (median) "
             f"| {b} / {a} map elements (median) >= 100x "
             f"| {a} decision ms median, p99 (p99 / median <= {TAIL_GOAL:g}) |",
             "|---|---|---|---|---|---|---|"]
    ratios = []
    for world, row in summary["worlds"].items():
        x, y = row.get(a), row.get(b)
        if x is None or y is None:
            continue

        def mark(ok: bool) -> str:
            return "met" if ok else "**not met**"

        med, p90, yp90, d50, d99 = (v if v is not None else math.nan for v in (
            x["path_ratio_median"], x["path_ratio_p90"], y["path_ratio_p90"],
            x["decision_ms_median"], x["decision_ms_p99"]))
        cpu = y["cpu_s_median"] / x["cpu_s_median"] if x["cpu_s_median"] else math.nan
        ratios.append(cpu)
        el = y["map_elements_median"] / x["map_elements_median"]
        lines.append(
            f"| {world} | {x['success']}/{x['runs']} ({mark(x['success'] == x['runs'])}) "
            f"| {_fmt(med)} ({mark(med <= 1.10)}) | {_fmt(p90)} vs {_fmt(yp90)} "
            f"({mark(p90 <= P90_SLACK * yp90)}) | {_fmt(cpu, 1)}x "
            f"| {_fmt(el, 0)}x ({mark(el >= 100)}) "
            f"| {_fmt(d50)}, {_fmt(d99)}: {_fmt(d99 / d50, 1)}x ({mark(d99 <= TAIL_GOAL * d50)}) |")
    cpu = _pct(ratios, 50)
    lines += ["", f"Planning CPU {b} / {a}, the median over the worlds of the ratio of their "
              f"medians: {_fmt(cpu, 1)}x (goal >= {CPU_GOAL:g}x: "
              f"{'met' if cpu >= CPU_GOAL else 'not met'})."]
    return "\n".join(lines)
