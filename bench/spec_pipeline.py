"""Time parse + check + compile of every shipped spec; print the median per spec.

Usage: python bench/spec_pipeline.py [--repeat N]

Each phase is timed separately on the same text (read once), N times, after
one warm-up run (which also builds the lark parser once, as a CLI run would).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import compile_ast
from rtaa.spec.parser import parse_text, read_source

SPECS = sorted((Path(__file__).resolve().parent.parent / "specs").glob("*.mission"))


def _median_ms(fn, repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=50)
    args = parser.parse_args()
    t0 = time.perf_counter()
    parse_text(read_source(SPECS[0]), str(SPECS[0]))
    print(f"parser construction + first parse: {(time.perf_counter() - t0) * 1e3:.1f} ms")
    print(
        f"{'spec':<22} {'lines':>5} {'parse ms':>9} {'check+compile ms':>17} "
        f"{'automaton ms':>13} {'total ms':>9}"
    )
    for path in SPECS:
        text = read_source(path)
        tree = parse_text(text, str(path))
        mission, diagnostics, _ = compile_ast(tree, str(path))
        assert mission is not None, diagnostics
        name = str(path)
        parse = _median_ms(lambda t=text, n=name: parse_text(t, n), args.repeat)
        check = _median_ms(lambda t=tree, n=name: compile_ast(t, n), args.repeat)
        build = _median_ms(lambda m=mission: MissionAutomaton.from_mission(m), args.repeat)
        print(
            f"{path.name:<22} {text.count(chr(10)):>5} {parse:>9.2f} {check:>17.2f} "
            f"{build:>13.2f} {parse + check + build:>9.2f}"
        )


if __name__ == "__main__":
    main()
