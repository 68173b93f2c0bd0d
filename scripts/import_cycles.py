#!/usr/bin/env python3
"""Finds import circles between the files of each crate: `crate::a` named in a.rs's
neighbour b.rs and `crate::b` named in a.rs make a circle (issue 41: no circle inside a
crate). A file's module is its path under src/ (`src/a/b.rs` and `src/a/b/mod.rs` are
`a::b`); a use of `crate::a::b::c` counts as an edge to the longest module prefix that
exists. Unit tests (`#[cfg(test)] mod tests` to the end of the file) are left out.

  python3 scripts/import_cycles.py            # every crate; exit 1 on a circle
"""
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
USE = re.compile(r"\bcrate::((?:[a-z_][a-z0-9_]*::)*[a-z_][a-z0-9_]*|\{)")
GROUP = re.compile(r"use\s+crate::\{([^;]*)\};", re.S)


def modules(src):
    found = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "mod":
            parts = parts[:-1]
        if parts in (["lib"], ["main"]):
            parts = []
        found["::".join(parts)] = f
    return found


def code(path):
    text = path.read_text()
    cut = re.search(r"#\[cfg\(test\)\]\s*mod tests", text)
    text = text[: cut.start()] if cut else text
    return "\n".join(l for l in text.splitlines() if not l.lstrip().startswith("//"))


def targets(text, mods):
    names = [m.group(1) for m in USE.finditer(text) if m.group(1) != "{"]
    for g in GROUP.finditer(text):
        names += [p.strip().split("::{")[0] for p in re.split(r",(?![^{]*\})", g.group(1)) if p.strip()]
    out = set()
    for name in names:
        parts = name.split("::")
        for n in range(len(parts), 0, -1):
            if "::".join(parts[:n]) in mods:
                out.add("::".join(parts[:n]))
                break
    return out


def cycles(graph):
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    return out


def main():
    bad = 0
    for src in sorted(ROOT.glob("crates/*/src")) + [ROOT / "python" / "src"]:
        mods = modules(src)
        graph = {m: {t for t in targets(code(f), mods) if t != m and t != ""} for m, f in mods.items()}
        # A parent module declaring its children is not an import.
        for comp in cycles(graph):
            bad += 1
            print(f"{src.parent.name}: import circle between {', '.join(comp)}")
    print(f"import circles: {bad}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
