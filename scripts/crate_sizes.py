#!/usr/bin/env python3
"""Non-test lines of each crate's src/ (a file's trailing `#[cfg(test)] mod tests` left out)
and its share of the workspace's: no crate should hold more than 15 % (issue 41).

  python3 scripts/crate_sizes.py            # exit 1 if a crate holds more than --limit %
"""
import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def lines(src):
    total = 0
    for f in src.rglob("*.rs"):
        text = f.read_text()
        cut = re.search(r"#\[cfg\(test\)\]\s*mod tests", text)
        total += (text[: cut.start()] if cut else text).count("\n")
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=float, default=15.0)
    args = ap.parse_args()
    sizes = {p.parent.name: lines(p) for p in sorted(ROOT.glob("crates/*/src"))}
    sizes["python"] = lines(ROOT / "python" / "src")
    whole = sum(sizes.values())
    over = 0
    for name, n in sorted(sizes.items(), key=lambda kv: -kv[1]):
        share = 100.0 * n / whole
        over += share > args.limit
        print(f"{name:>14} {n:6d} {share:5.1f} %{'  over the limit' if share > args.limit else ''}")
    print(f"{'workspace':>14} {whole:6d}")
    sys.exit(1 if over else 0)


if __name__ == "__main__":
    main()
