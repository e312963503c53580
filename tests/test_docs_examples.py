"""Every example command in README.md and docs/*.md runs from a fresh clone as written, and
every relative link in them points at a file (and heading) that exists.

The examples are the `vrmap ...` and `python -m cantools ...` lines of each page's code
blocks: fenced blocks without a language or marked sh/bash/shell/console, and indented
blocks. Synopses with [options], `a|b` or FILE placeholders are not examples, nor are lines
with a `$ ` prompt (a transcript: a command and what it printed), lines drawn with
box-drawing characters (diagrams), or commands for the user's own Dask cluster
(`tcp://`). A page's examples run one after another in one scratch directory of their own
that stands in for the clone's root (it links `firmware_proto/`, which the decode examples
read, `examples/`, whose study file the study example runs, and `urdf/`), so a later
example finds what an earlier one wrote. `vrmap` is `python -m vrmap` of this tree.

One test per page runs that page's examples in order, so the order holds however pytest-xdist
distributes the tests (two workers run two pages at once); it goes on past a failing
example and reports every one that failed.

Examples for a real base (`--bus socketcan`) need hardware this machine does not have:
they go through the CLI's own parser instead, so a renamed or removed option still fails.
To keep the file near a minute on two cores, SHORTENED runs some examples with a move
budget or in kinematic mode; the full runs they stand for are tested elsewhere
(tests/test_assembly.py, tests/test_cli.py, tests/test_cli_faults.py).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from vrmap.app.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))]
"""Every page whose examples run and whose links are checked, README first."""
GUIDE = ["README.md", "docs/command-line.md", "docs/your-robot.md",
         "docs/hardware-in-the-loop.md", "docs/batches.md", "docs/files.md",
         "docs/results.md"]
"""The front door and the guide's pages: each must exist."""
LINKED = ("firmware_proto", "examples", "urdf")
"""What the scratch clone root links from the repository."""

_LAB_MOVES = 3
"""Moves of a shortened physics run: enough to bring the wheels up, drive and write it all."""
SHORTENED = {
    # physics over a pty pair / a faulty bus: the bus path, not the whole lab (exit 1:
    # the move budget ran out)
    "vrmap run --bus serial": (f"vrmap run --bus serial --max-moves {_LAB_MOVES}", 1),
    "vrmap run --fault loss=0.05,delay=0.002":
        (f"vrmap run --fault loss=0.05,delay=0.002 --max-moves {_LAB_MOVES}", 1),
    # a frame per visit: the full 20 x 20 m run draws for seconds; three frames make a gif
    "vrmap run --mode kinematic --world large --animate --out out/large":
        (f"vrmap run --mode kinematic --world large --animate --out out/large "
         f"--max-moves {_LAB_MOVES}", 1),
    # the map round trip with a budget: the map so far is saved, then grown (physics, so
    # the vrmap-out/bus.log a decode example reads is a real one)
    "vrmap run --save-map lab-map.json":
        (f"vrmap run --save-map lab-map.json --max-moves {_LAB_MOVES}", 1),
    "vrmap run --map lab-map.json --goal 0.45,0.45 --start 5.5,0.5":
        (f"vrmap run --map lab-map.json --goal 0.45,0.45 --start 5.5,0.5 "
         f"--max-moves {_LAB_MOVES}", 1),
    # the live view on any free port (8765 may be taken on a test machine), briefly
    "vrmap run --live": (f"vrmap run --live 0 --max-moves {_LAB_MOVES}", 1),
    # the three trials reach their goals in kinematic mode too
    "vrmap trials --out out/trials": ("vrmap trials --out out/trials --mode kinematic", 0),
    # 8 cases x 100 trials take a minute; one trial per case runs the same code
    "vrmap sweep --all --trials 100 --out out/sweep":
        ("vrmap sweep --all --trials 1 --out out/sweep", 0),
    # resumed to two trials per case: the first is kept, only the second runs
    "vrmap sweep --all --trials 100 --out out/sweep --resume":
        ("vrmap sweep --all --trials 2 --out out/sweep --resume", 0),
    # UMBmark on 1 m squares instead of 4 m: 37 s simulated instead of 85 s, each
    "vrmap drive --pattern umbmark --mismatch radius=0.03 --out out/umbmark":
        ("vrmap drive --pattern umbmark --mismatch radius=0.03 --size 1 --out out/umbmark", 0),
    "vrmap drive --pattern umbmark --mismatch radius=0.03 --calibration "
    "out/calibrate/calibration.json --out out/umbmark-calibrated":
        ("vrmap drive --pattern umbmark --mismatch radius=0.03 --size 1 --calibration "
         "out/calibrate/calibration.json --out out/umbmark-calibrated", 0),
}
"""Example -> (what this file runs instead, its expected exit status)."""
_PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[a-z]+)?$")
_DIAGRAM = re.compile(r"[\u2500-\u25ff]")
_SHELL_FENCES = {"", "sh", "bash", "shell", "console"}
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_MACHINE_PATH = re.compile(r"(?<![\w.])/(work|home|tmp|root)/")


def page_examples(page: str) -> list[str]:
    """The example commands of a page's code blocks, in order, comments removed and
    backslash continuations joined; `a && b` gives a and b."""
    out, pending, fence = [], "", None
    for line in (ROOT / page).read_text().splitlines():
        if line.startswith("```"):
            fence = line[3:].strip().lower() if fence is None else None
            pending = ""
            continue
        code_line = fence in _SHELL_FENCES if fence is not None else line.startswith("    ")
        if not code_line or _DIAGRAM.search(line):
            pending = ""
            continue
        text = pending + line.strip()
        if text.endswith("\\"):
            pending = text[:-1]
            continue
        pending = ""
        code = re.split(r"(?:^|\s)#", text)[0].strip()
        for part in code.split("&&"):
            part = part.strip()
            if not (part.startswith("vrmap ") or part.startswith("python -m cantools ")):
                continue  # not a command of ours ($ transcripts, sudo, candump, ...)
            words = shlex.split(part.replace("<", " < "))
            if words[0] == "vrmap" and words[1].endswith(":"):
                continue  # an error message a transcript shows
            if any(w.startswith("tcp://") for w in words):  # the user's own cluster
                continue
            if any("[" in w or "|" in w or _PLACEHOLDER.match(w) for w in words):
                continue  # a synopsis
            out.append(" ".join(words))
    return out


EXAMPLES = {page: page_examples(page) for page in PAGES}
ALL_EXAMPLES = [e for examples in EXAMPLES.values() for e in examples]


def test_the_pages_have_examples_and_the_readme_table_names_examples_that_run():
    for page in GUIDE:
        assert (ROOT / page).is_file(), page
    assert len(ALL_EXAMPLES) >= 15
    assert set(SHORTENED) <= set(ALL_EXAMPLES), "SHORTENED names an example the docs lost"
    assert any("--world depot" in e for e in ALL_EXAMPLES)
    assert any(".map" not in e and "--world den101d" in e for e in ALL_EXAMPLES)
    assert any(e.startswith("vrmap study examples/") for e in ALL_EXAMPLES)
    assert any(e.startswith("python -m cantools") for e in ALL_EXAMPLES)
    # the README's commands at a glance: each "e.g." is an example some page runs
    table = [line for line in (ROOT / "README.md").read_text().splitlines()
             if line.startswith("| `vrmap ")]
    assert len(table) == 8, "run, trials, sweep, study, serve, show, check, drive"
    for row in table:
        example = re.findall(r"`([^`]+)`", row.rstrip(" |").rsplit("|", 1)[1])[0]
        assert example in ALL_EXAMPLES, f"README's table names {example!r}, no page runs it"


def _prose(text: str) -> str:
    """A page without its link targets (checked by the link test)."""
    return _LINK.sub("]()", text)


@pytest.mark.parametrize("page", GUIDE)
def test_a_guide_page_names_no_path_outside_the_clone(page: str):
    text = _prose((ROOT / page).read_text())
    assert "../" not in text, f"{page}: ../ outside a link"
    assert not _MACHINE_PATH.search(text), f"{page}: a machine path"  # no /tmp/, /home/ ...


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces
    to hyphens."""
    text = re.sub(r"[`*\\]", "", heading.strip().lstrip("#").strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    out, fenced = set(), False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and re.match(r"#{1,6} ", line):
            out.add(slug(line))
    return out


def _links(page: str) -> list[str]:
    """The link targets of a page outside its code."""
    text, fenced, kept = (ROOT / page).read_text(), False, []
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and not line.startswith("    "):
            kept.append(re.sub(r"`[^`]*`", "", line))
    return _LINK.findall("\n".join(kept))


@pytest.mark.parametrize("page", PAGES)
def test_every_relative_link_points_at_what_exists(page: str):
    here = (ROOT / page).parent
    bad = []
    for target in _links(page):
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        file = (here / path).resolve() if path else ROOT / page
        if not file.exists() or ROOT.resolve() not in [file, *file.parents]:
            bad.append(f"{target}: no such file in the repository")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            bad.append(f"{target}: no heading #{anchor} in {file.relative_to(ROOT)}")
    assert not bad, f"{page}: " + "; ".join(bad)


@dataclass
class Outcome:
    example: str
    ok: bool
    why: str = ""


def run_example(example: str, root: Path) -> Outcome:
    command_line, status = SHORTENED.get(example, (example, 0))
    words = shlex.split(command_line)
    if "socketcan" in words:
        try:
            build_parser().parse_args(words[1:])  # exits 2 on an unknown option or bad value
        except SystemExit as exc:
            return Outcome(example, False, f"the parser refused it (exit {exc.code})")
        return Outcome(example, True)
    stdin = None
    if "<" in words:
        at = words.index("<")
        source = root / words[at + 1]
        if not source.exists():
            return Outcome(example, False, f"{words[at + 1]}: no earlier example wrote it")
        stdin = source.read_bytes()
        words = words[:at]
    if words[0] == "vrmap":
        command = [sys.executable, "-m", "vrmap", *words[1:]]
    else:
        command = [sys.executable, *words[1:]]
    proc = subprocess.run(command, cwd=root, input=stdin, capture_output=True,
                          timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    stderr = proc.stderr.decode(errors="replace")
    if proc.returncode != status:
        return Outcome(example, False, f"exit {proc.returncode}, not {status}: {stderr}")
    if "Traceback" in stderr:
        return Outcome(example, False, stderr)
    if words[0] != "vrmap" and not (b"Heartbeat" in proc.stdout
                                    and b"Set_Input_Vel" in proc.stdout):
        return Outcome(example, False, "decoded no Heartbeat and Set_Input_Vel")
    return Outcome(example, True)


@pytest.mark.parametrize("page", [p for p in PAGES if EXAMPLES[p]])
def test_the_examples_of_a_page_run_in_order(page: str, tmp_path: Path):
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name)
    failed = [o for o in (run_example(e, tmp_path) for e in EXAMPLES[page]) if not o.ok]
    assert not failed, f"{page}: " + "\n\n".join(f"{o.example}\n  {o.why}" for o in failed)
