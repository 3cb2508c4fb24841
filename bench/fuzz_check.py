"""Fuzz `rtaa check`: mutated, special-number and oversized specs, in-process and
through the CLI; print tried, failed, the slowest case and the peak memory.

Usage: python bench/fuzz_check.py [--cases N] [--cli N] [--seed S]

In-process, each case runs `check_text` (and, when it accepts, the mission's
automaton and its summary) and fails on any exception. Through the CLI, each
case is a file given to ``rtaa check`` in its own process, and fails on exit 3,
a traceback on stderr or a timeout. Targets: 0 failures, every case under 5 s,
the whole run under 500 MB (the peak RSS of this process covers every
in-process case; each CLI case's own peak is read from its rusage).

Cases are drawn deterministically from the seed:
- mutations of the shipped specs: characters deleted, duplicated, swapped or
  inserted (braces, quotes, operators, odd line breaks, non-ASCII), lines
  deleted or duplicated, tokens spliced between specs;
- special numbers: every number of a spec replaced by one of 0, -0, -1,
  1e308, 1e309, 5e-324, 1e-320, 2^53 + 1, 1e9, 0.3, 1e-7 …, with its unit kept,
  dropped or swapped;
- oversized: up to the byte limit of repeated blocks, many checkpoints, rules
  and faults, formulas nested to the limit, lines of 100,000 characters.
"""

from __future__ import annotations

import argparse
import os
import random
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import check_text
from rtaa.spec.diagnostics import render
from rtaa.spec.feasibility import Progress, lower_bound

ROOT = Path(__file__).resolve().parent.parent
SPECS = [p.read_text() for p in sorted((ROOT / "specs").glob("*.mission"))]
SPECIAL = ["0", "-0", "-1", "1e308", "1e309", "5e-324", "1e-320", "9007199254740993",
           "1e9", "1e7", "0.3", "1e-7", "-1e308", "3.0000000000000004", "100000", "16", "17"]
UNITS = ["", " m", " km", " s", " min", " m/s", " km/h", " L", " m/s2", " Hz"]
NOISE = ["{", "}", ";", '"', "#", "..", "->", "==", "=", "\n", "\f", "\v", "\u2028", "\x85",
         "\r", "\t", "é", "\ufeff", "\x00", "9" * 40, "mission", "fault", "within", "-"]
_NUMBER = re.compile(
    r"(?<![A-Za-z_0-9.])-?\d+(?:\.\d+)?(?:e-?\d+)?(?:\s*(?:m/s2|m/s|km/h|km|min|Hz|m|s|L)\b)?"
)


def _mutated(rng: random.Random) -> str:
    text = rng.choice(SPECS)
    for _ in range(rng.randint(1, 6)):
        kind = rng.randrange(6)
        i = rng.randrange(len(text) + 1)
        if kind == 0:
            text = text[:i] + text[i + rng.randint(1, 20):]
        elif kind == 1:
            text = text[:i] + rng.choice(NOISE) + text[i:]
        elif kind == 2:
            j = min(len(text), i + rng.randint(1, 200))
            text = text[:j] + text[i:j] + text[j:]
        elif kind == 3:
            lines = text.split("\n")
            k = rng.randrange(len(lines))
            if rng.random() < 0.5:
                lines.insert(k, lines[rng.randrange(len(lines))])
            else:
                lines.pop(k)
            text = "\n".join(lines)
        elif kind == 4:
            other = rng.choice(SPECS)
            j = rng.randrange(len(other))
            text = text[:i] + other[j:j + rng.randint(1, 300)] + text[i:]
        else:
            j = rng.randrange(len(text) + 1)
            a, b = sorted((i, j))
            text = text[:a] + text[b:b + (b - a)] + text[a:b] + text[b + (b - a):]
    return text


def _special(rng: random.Random) -> str:
    text = rng.choice(SPECS)
    matches = list(_NUMBER.finditer(text))
    for m in rng.sample(matches, k=min(len(matches), rng.randint(1, 4))):
        unit = re.sub(r"^-?[\d.e-]+\s*", "", m.group(0))
        number = rng.choice(SPECIAL)
        choice = rng.random()
        replaced = f"{number} {unit}".strip() if choice < 0.7 else (
            number if choice < 0.85 else number + rng.choice(UNITS))
        text = text.replace(m.group(0), replaced, 1)
    return text


def _oversized(rng: random.Random) -> str:
    base = rng.choice(SPECS)
    kind = rng.randrange(5)
    head, _, tail = base.partition("    goal")
    if kind == 0:
        block = "    checkpoint C{} {{ lane 0; from 10 m to 20 m }}\n"
        n = rng.choice([100, 1000, 5000])
        return head + "".join(block.format(k) for k in range(n)) + "    goal" + tail
    if kind == 1:
        rule = "    rule r{}: whenever speed > 1 m/s then eventually within 0.2 s lane == 1\n"
        n = rng.choice([100, 1000, 5000])
        return head + "".join(rule.format(k) for k in range(n)) + "    goal" + tail
    if kind == 2:
        depth = rng.choice([10, 63, 64, 65, 500])
        formula = "(" * depth + "lane == 1" + ")" * depth
        return head + f"    rule deep: always {formula}\n    goal" + tail
    if kind == 3:
        return "# " + "x" * rng.choice([100_000, 999_000, 1_000_001]) + "\n" + base
    found = re.search(r"mission (\w+)", base)
    name = found.group(1) if found else "m"
    faults = "".join(
        f"faults s{k} for {name} {{\n"
        f"    fault f: infeasibility {{ active when time >= {k} s; severity mild }}\n}}\n"
        for k in range(rng.choice([100, 2000]))
    )
    return base + faults


GENERATORS: list[tuple[Callable[[random.Random], str], int]] = [
    (_mutated, 48), (_special, 48), (_oversized, 4),
]
"""Each generator with its share of the cases, in percent (oversized cases take
a second each to parse: a few percent of them is hundreds)."""


def cases(n: int, seed: int) -> Iterator[str]:
    """`n` fuzzed spec texts, deterministic in `seed`."""
    rng = random.Random(seed)
    schedule = [g for g, share in GENERATORS for _ in range(share)]
    for k in range(n):
        yield schedule[k % len(schedule)](rng)


def _in_process(text: str) -> bool:
    """Check `text` as `rtaa check --summary` would; whether it was accepted."""
    result = check_text(text, "fuzz.mission")
    render(result.diagnostics, result.source)
    if result.mission is not None:
        lower_bound(result.mission, Progress.at_start(result.mission))
        MissionAutomaton.from_mission(result.mission)
    return result.ok


def _cli(path: Path) -> tuple[bool, float, float, str]:
    start = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    try:
        done = subprocess.run([sys.executable, "-m", "rtaa.cli", "check", str(path)],
                              capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        return False, time.perf_counter() - start, 0.0, "timeout"
    rss = max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) / 1024
    bad = done.returncode not in (0, 1, 2) or "Traceback" in done.stderr
    return not bad, time.perf_counter() - start, rss, f"exit {done.returncode}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_500)
    parser.add_argument("--cli", type=int, default=320)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    failed: list[tuple[int, str]] = []
    slowest = (0.0, -1)
    accepted = 0
    t0 = time.perf_counter()
    for k, text in enumerate(cases(args.cases, args.seed)):
        start = time.perf_counter()
        try:
            accepted += _in_process(text)
        except Exception as err:  # a failure: that is what this bench counts
            failed.append((k, f"{type(err).__name__}: {err}"[:200]))
        elapsed = time.perf_counter() - start
        slowest = max(slowest, (elapsed, k))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"in-process: tried {args.cases}, failed {len(failed)}, "
          f"accepted {accepted}, slowest {slowest[0]:.3f} s (case {slowest[1]}), "
          f"peak RSS {peak:.0f} MB, "
          f"{time.perf_counter() - t0:.0f} s in all")
    for k, why in failed[:10]:
        print(f"  case {k}: {why}")

    with tempfile.TemporaryDirectory(prefix="rtaa_fuzz_") as scratch:
        paths = []
        for k, text in enumerate(cases(args.cli, args.seed + 1)):
            path = Path(scratch) / f"case{k}.mission"
            path.write_bytes(text.encode("utf-8"))
            paths.append(path)
        workers = max(1, min(4, (os.cpu_count() or 2)))
        with ThreadPoolExecutor(workers) as pool:
            outcomes = list(pool.map(_cli, paths))
    bad = [(k, why) for k, (ok, _, _, why) in enumerate(outcomes) if not ok]
    slow = max((t, k) for k, (_, t, _, _) in enumerate(outcomes))
    child = max(rss for _, _, rss, _ in outcomes)
    print(f"cli: tried {args.cli}, failed {len(bad)} (exit 3, traceback or timeout), "
          f"slowest {slow[0]:.2f} s (case {slow[1]}, process start included), "
          f"peak child RSS {child:.0f} MB")
    for k, why in bad[:10]:
        print(f"  case {k}: {why}")


if __name__ == "__main__":
    main()
