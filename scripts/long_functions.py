#!/usr/bin/env python3
"""Lists the functions of crates/*/src longer than a limit (default 80 lines), outside
`#[cfg(test)]` modules, tests/, benches/ and examples/: the rule of DEVELOPERS.md that a
function doing more is split into named phases.

    python3 scripts/long_functions.py [--limit 80]

Prints `LINES FILE LINE NAME` per function, longest first, then the count; exits 1 if any.
A rough brace matcher (strings, chars and line comments stripped), enough for this code base.
"""
import argparse
import os
import re
import sys

FN = re.compile(r'\s*(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?(async\s+)?fn\s+(\w+)')


def test_module_start(lines):
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ''
        if line.strip() == '#[cfg(test)]' and re.match(r'\s*mod \w+', nxt) \
                and not nxt.rstrip().endswith(';'):
            return i
    return len(lines)


def code_of(line):
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])'", "''", line)
    return re.sub(r'//.*', '', line)


def long_functions(path, shown, limit):
    lines = open(path, encoding='utf-8').read().split('\n')
    end = test_module_start(lines)
    found = []
    for i in range(end):
        m = FN.match(lines[i])
        if not m:
            continue
        depth, started, j = 0, False, i
        while j < end:
            code = code_of(lines[j])
            for ch in code:
                if ch == '{':
                    depth, started = depth + 1, True
                elif ch == '}':
                    depth -= 1
            if started and depth == 0:
                break
            if not started and code.rstrip().endswith(';'):
                break
            j += 1
        if started and j - i + 1 > limit:
            found.append((j - i + 1, shown, i + 1, m.group(6)))
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--limit', type=int, default=80)
    args = parser.parse_args()
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
    found = []
    for folder, _, files in os.walk(os.path.join(root, 'crates')):
        rel = os.path.relpath(folder, root)
        if any(f'/{part}' in f'/{rel}' for part in ('tests', 'benches', 'examples')):
            continue
        for name in files:
            if name.endswith('.rs'):
                path = os.path.join(folder, name)
                found += long_functions(path, os.path.relpath(path, root), args.limit)
    for row in sorted(found, reverse=True):
        print(*row)
    print(f'{len(found)} functions longer than {args.limit} lines')
    sys.exit(1 if found else 0)


if __name__ == '__main__':
    main()
