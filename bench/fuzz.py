#!/usr/bin/env python3
"""The long fuzz profile (issue 8): random designs through the design path, counted by outcome.

Usage::

    python bench/fuzz.py                       # 2,000 random examples
    python bench/fuzz.py -n 300 --seed 1       # fewer, reproducibly
    python bench/fuzz.py --failures out/fuzz   # also write every failing design there

The examples and the judgement are those of ``tests/test_fuzz.py`` (``tests/fuzzing.py``),
but a failure does not stop the run: every example is run once (no shrinking), and the
counts of every outcome are printed at the end, with the design file of every failure
(``pytest tests/test_fuzz.py`` with ``SCISSORFAB_FUZZ=long`` shrinks a failure instead).
Progress goes to stderr every ``--every`` examples.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

from fuzzing import design_text, designs, run_case  # noqa: E402


def _reason(outcome) -> str:
    """A refusal by its code, key and rule without numbers, so that alike ones count
    together; another outcome by its detail."""
    p = outcome.problem
    parts = [p.code.value, p.key, p.rule] if p is not None else [outcome.detail]
    # numbers out of the key too: a joint unit refused at matched vertex 3 and one at 7
    # are the same refusal
    text = ": ".join(re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", x) for x in parts if x)
    return text[:110]


def _path(folder: Path, k: int) -> Path:
    return folder / f"failure-{k:03d}.toml"


def _save(folder: Path, k: int, design, outcome) -> None:
    """The failing design file, its outcome in comments at the top."""
    folder.mkdir(parents=True, exist_ok=True)
    _path(folder, k).write_text("# " + outcome.failure.replace("\n", "\n# ") + "\n"
                                + design_text(design), encoding="utf-8")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", "--examples", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=None, help="hypothesis seed (default random)")
    ap.add_argument("--failures", type=Path, default=None,
                    help="folder for the design file of every failing example")
    ap.add_argument("--every", type=int, default=50, help="progress line every N examples")
    args = ap.parse_args(argv)

    counts: Counter = Counter()
    failures = []
    kinds: Counter = Counter()
    reasons: Counter = Counter()
    start = time.perf_counter()
    slowest = [0.0, ""]

    @settings(max_examples=args.examples, deadline=None, database=None,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(design=designs())
    def run(design):
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="scissorfab-fuzz-") as folder:
            outcome = run_case(design, Path(folder))
        took = time.perf_counter() - t0
        if took > slowest[0]:
            slowest[:] = [took, design.describe()]
        counts[outcome.kind] += 1
        if outcome.kind.startswith("refused"):
            reasons[_reason(outcome)] += 1
        kinds[("closed" if design.source_closed else "open") + "->"
              + ("closed" if design.target_closed else "open")
              + (" +opt" if design.optimize else "")] += 1
        if not outcome.ok:
            failures.append((design, outcome))
            print(f"failure {len(failures)}: {design.describe()}: {outcome.kind}: "
                  f"{outcome.detail[:300]}", file=sys.stderr, flush=True)
            if args.failures:
                _save(args.failures, len(failures), design, outcome)
        n = sum(counts.values())
        if args.every and n % args.every == 0:
            print(f"[{time.perf_counter() - start:7.0f} s] {n} examples: "
                  + ", ".join(f"{k} {v}" for k, v in counts.most_common()),
                  file=sys.stderr, flush=True)

    if args.seed is not None:
        run = seed(args.seed)(run)
    run()
    total = sum(counts.values())
    elapsed = time.perf_counter() - start
    print(f"{total} examples in {elapsed:.0f} s ({elapsed / max(total, 1):.2f} s each; "
          f"slowest {slowest[0]:.1f} s: {slowest[1]})")
    print("outcomes:")
    for kind, n in sorted(counts.items(), key=lambda kv: (kv[0].startswith("FAIL"), -kv[1])):
        print(f"  {n:6d}  {kind}")
    if reasons:
        print("refusals (numbers as #):")
        for reason, n in reasons.most_common(12):
            print(f"  {n:6d}  {reason}")
    print("kinds of example:")
    for kind, n in sorted(kinds.items()):
        print(f"  {n:6d}  {kind}")
    for k, (design, outcome) in enumerate(failures):
        print(f"\nfailure {k + 1}: {design.describe()}: {outcome.kind}\n  {outcome.detail[:400]}")
        if args.failures:
            print(f"  design file: {_path(args.failures, k + 1)}")
    print(f"\n{len(failures)} failure(s) in {total} examples")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
