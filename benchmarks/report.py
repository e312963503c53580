"""Tables of the comparison: per world and contender, and vrmap against D* Lite on the same runs."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from benchmarks.contenders import Record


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
        f"(goal >= 5x: {'met' if cpu >= 5 else 'not met'}); map elements {_fmt(el, 0)}x "
        f"(goal >= 100x: {'met' if el >= 100 else 'not met'}); success {a} {wins[a]}/{total}, "
        f"{b} {wins[b]}/{total}; path length {a} / {b} = {_fmt(_pct(all_len, 50))} (median).",
    ]
    return "\n".join(lines)


def results_json(records: list[Record], worlds: list[str], contenders: list[str]) -> dict:
    """{"worlds": {world: {contender: {runs, success, path_ratio_median, path_ratio_p90,
    cpu_s_median, map_elements_median}}}}; NaN (no successful run) as null."""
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
            out[world][name] = {
                "runs": len(runs), "success": sum(r.success for r in runs),
                "path_ratio_median": num(_pct(ratio, 50)), "path_ratio_p90": num(_pct(ratio, 90)),
                "cpu_s_median": num(_pct([r.cpu_s for r in runs], 50)),
                "map_elements_median": num(_pct([r.elements for r in runs], 50))}
    return {"worlds": out}


def goal_table(summary: dict, a: str = "vrmap", b: str = "dstar-lite") -> str:
    """Markdown: per world, `a` against the goals of issue 15 relative to `b` (success = runs,
    path / optimum median <= 1.10 and p90 <= b's, planning CPU >= 5x and map elements
    >= 100x below b's, both as ratios of the medians)."""
    lines = [f"| world | {a} success | path / optimum median <= 1.10 | p90 <= {b}'s "
             f"| {b} / {a} CPU (median) >= 5x | {b} / {a} map elements (median) >= 100x |",
             "|---|---|---|---|---|---|"]
    for world, row in summary["worlds"].items():
        x, y = row.get(a), row.get(b)
        if x is None or y is None:
            continue

        def mark(ok: bool) -> str:
            return "met" if ok else "**not met**"

        med, p90, yp90 = (v if v is not None else math.nan for v in (
            x["path_ratio_median"], x["path_ratio_p90"], y["path_ratio_p90"]))
        cpu = y["cpu_s_median"] / x["cpu_s_median"] if x["cpu_s_median"] else math.nan
        el = y["map_elements_median"] / x["map_elements_median"]
        lines.append(
            f"| {world} | {x['success']}/{x['runs']} ({mark(x['success'] == x['runs'])}) "
            f"| {_fmt(med)} ({mark(med <= 1.10)}) | {_fmt(p90)} vs {_fmt(yp90)} "
            f"({mark(p90 <= yp90)}) | {_fmt(cpu, 1)}x ({mark(cpu >= 5)}) "
            f"| {_fmt(el, 0)}x ({mark(el >= 100)}) |")
    return "\n".join(lines)
