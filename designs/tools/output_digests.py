"""Digests of every output of the shipped designs, to show that a change leaves them alone.

Builds every ``designs/*.toml`` with ``scissorfab build --no-slice`` (one after another, in
subprocesses, with ``SOURCE_DATE_EPOCH`` and ``PYTHONHASHSEED`` fixed, as
``tests/builds.py`` does) and writes the SHA-256 of every file. ``report.json`` is digested
without its measured times (``time_ms``, ``seconds``), which are the only thing allowed to
differ between two builds of one commit (``tests/test_determinism.py``). A refused design
is recorded by its exit status and its one line.

    python designs/tools/output_digests.py --json before.json [--only NAME ...]
    python designs/tools/output_digests.py --compare before.json after.json

``--compare`` prints every design and file whose digest differs, and exits 1 if any does.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: Keys of report.json that hold measured durations.
TIMING_KEYS = frozenset({"time_ms", "seconds"})
SOURCE_DATE_EPOCH = "1700000000"


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def file_digest(path: Path) -> str:
    data = path.read_bytes()
    if path.name == "report.json":
        data = json.dumps(_without_timings(json.loads(data)), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def folder_digests(folder: Path) -> dict:
    """:func:`file_digest` of every file under ``folder``, by its path inside it."""
    return {str(p.relative_to(folder)): file_digest(p)
            for p in sorted(folder.rglob("*")) if p.is_file()}


def build_digests(design: Path, work: Path) -> dict:
    out = work / design.stem
    env = dict(os.environ, PYTHONHASHSEED="0", SOURCE_DATE_EPOCH=SOURCE_DATE_EPOCH,
               OPENBLAS_NUM_THREADS="1")
    clock = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "scissorfab", "build", str(design), "--out",
                           str(out), "--no-slice"], cwd=ROOT, env=env, capture_output=True,
                          text=True)
    row: dict = {"status": done.returncode, "seconds": round(time.perf_counter() - clock, 1)}
    if done.returncode != 0:
        row["line"] = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ""
        return row
    row["files"] = folder_digests(out)
    return row


def compare(a: dict, b: dict) -> list:
    """Lines naming every design and file whose outcome differs between ``a`` and ``b``."""
    lines = []
    for name in sorted(set(a) | set(b)):
        x, y = a.get(name), b.get(name)
        if x is None or y is None:
            lines.append(f"{name}: only in {'the second' if x is None else 'the first'}")
            continue
        if x["status"] != y["status"] or x.get("line") != y.get("line"):
            lines.append(f"{name}: status {x['status']} -> {y['status']}")
        fx, fy = x.get("files", {}), y.get("files", {})
        for f in sorted(set(fx) | set(fy)):
            if fx.get(f) != fy.get(f):
                lines.append(f"{name}: {f} differs")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the digests here")
    ap.add_argument("--only", nargs="*", help="design stems to build (default: all)")
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.loads(Path(p).read_text()) for p in args.compare)
        lines = compare(a, b)
        for line in lines:
            print(line)
        n = sum(len(r.get("files", {})) for r in b.values())
        print(f"{len(a)} and {len(b)} designs, {n} files: "
              f"{'identical' if not lines else f'{len(lines)} differences'}")
        return 1 if lines else 0
    designs = sorted((ROOT / "designs").glob("*.toml"))
    if args.only:
        designs = [d for d in designs if d.stem in args.only]
    digests = {}
    with tempfile.TemporaryDirectory(prefix="scissorfab-digests-") as work:
        for design in designs:
            digests[design.stem] = row = build_digests(design, Path(work))
            print(f"{design.stem:<22} status {row['status']}  {row['seconds']:6.1f} s  "
                  f"{len(row.get('files', {}))} files", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
