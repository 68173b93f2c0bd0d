#!/usr/bin/env python3
"""Keeps one compiled dependency tree for every build of the workspace (crates/feature-pins).

Cargo compiles a dependency again whenever its features differ from an earlier build: the
README's first command (`cargo run --release -p dsdnet -- reproduce`) resolves features over
dsdnet alone, its test command (`cargo test --release --workspace`) over every member with
their dev-dependencies, and `pip install ./python` over the Python crate alone. Without pins
the second compiled 108 crates again (burn, burn-flex, ndarray, image among them), because
the Python crate's PyO3 macros turn on syn's `visit-mut` for every proc macro and numpy turns
on num-integer's `default`.

This script reads cargo's unit graph (`--unit-graph`, through RUSTC_BOOTSTRAP=1 on a stable
toolchain) of each of those builds and of each member's tests, and compares every registry
unit against the workspace's test build.

  python3 scripts/feature_pins.py --check   # exit 1 and list the units that would compile twice
  python3 scripts/feature_pins.py --write   # rewrite crates/feature-pins/Cargo.toml

`--write` empties the pins, finds every registry package whose features differ between
any of those builds and the workspace's test build, and pins the workspace's features
for it: `[dependencies]` for units built for the target, `[build-dependencies]` (with an
empty build script) for those built for proc macros and build scripts. Every member
depends on crates/feature-pins.
"""
import argparse
import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PINS = ROOT / "crates" / "feature-pins" / "Cargo.toml"
HEADER = """# Written by scripts/feature_pins.py --write: do not edit by hand (docs/performance.md,
# "One compiled dependency tree"). Every member depends on this crate so that a build of one
# member (dsdnet, the Python crate, a member's tests) resolves the same features as
# `cargo test --release --workspace` and reuses its compiled dependencies.
[package]
name = "feature-pins"
description = "Feature pins: one compiled dependency tree for every build of the workspace"
version.workspace = true
edition.workspace = true
license.workspace = true
rust-version.workspace = true
publish = false
build = "build.rs"

[lib]
path = "src/lib.rs"
test = false
doctest = false
"""


def unit_graph(args):
    env = dict(os.environ, RUSTC_BOOTSTRAP="1")
    cmd = ["cargo", *args, "--unit-graph", "-Z", "unstable-options"]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{out.stderr}")
    return json.loads(out.stdout)["units"]


def is_host(unit):
    # Units for proc macros and build scripts take the release profile's build-override,
    # opt-level 0; every target unit of this workspace is opt-level 3.
    return unit["profile"]["opt_level"] == "0"


def registry_features(units):
    """{(name, version, host): features} of the registry libraries a build compiles."""
    found = defaultdict(set)
    for u in units:
        if u["pkg_id"].startswith("registry") and u["mode"] == "build":
            name, version = u["pkg_id"].split("#")[1].split("@")
            found[(name, version, is_host(u))] |= set(u["features"])
    return found


def unit_keys(units):
    """A key per unit that changes when anything cargo hashes into it changes."""
    memo = {}

    def key(i):
        if i not in memo:
            u, p = units[i], units[i]["profile"]
            deps = tuple(sorted(key(d["index"]) for d in u["dependencies"]))
            memo[i] = hash((u["pkg_id"], u["target"]["name"], tuple(u["target"]["kind"]), u["mode"],
                            p["opt_level"], p["debuginfo"], tuple(u["features"]), deps))
        return memo[i]

    return [key(i) for i in range(len(units))]


def members():
    meta = subprocess.run(["cargo", "metadata", "--no-deps", "--format-version", "1"],
                          capture_output=True, text=True, cwd=ROOT, check=True)
    return [p["name"] for p in json.loads(meta.stdout)["packages"] if p["name"] != "feature-pins"]


def builds():
    """The builds that should reuse the workspace's test build."""
    out = [("README's first command", "build --release -p dsdnet"),
           ("pip install ./python", "build --release -p dsdnet-python --lib")]
    for m in members():
        if m != "dsdnet-python":  # tested from Python, no Rust test target
            out.append((f"{m}'s tests alone", f"test --release -p {m} --no-run"))
    return out


def check():
    workspace = unit_graph("test --release --workspace --no-run".split())
    shared = set(unit_keys(workspace))
    ws_packages = {u["pkg_id"] for u in workspace}
    bad = 0
    for what, args in builds():
        units = unit_graph(args.split())
        twice = sorted({u["pkg_id"].split("#")[1] for u, k in zip(units, unit_keys(units))
                        if k not in shared and u["pkg_id"].startswith("registry")
                        and u["pkg_id"] in ws_packages})
        print(f"{what} (cargo {args}): {len(twice)} dependencies compiled again")
        if twice:
            print("  " + ", ".join(twice))
            bad += 1
    return bad


def pins_toml(pins):
    lines = [HEADER]
    for section, host in (("dependencies", False), ("build-dependencies", True)):
        lines.append(f"[{section}]")
        chosen = sorted((n, v, f) for (n, v, h), f in pins.items() if h == host)
        majors = defaultdict(int)
        for n, _, _ in chosen:
            majors[n] += 1
        for name, version, features in chosen:
            key = f"{name}-{version.split('.')[0]}" if majors[name] > 1 else name
            default = "default" in features
            feats = ", ".join(f'"{f}"' for f in sorted(features) if f != "default")
            spec = [f'package = "{name}"'] if key != name else []
            spec += [f'version = "={version}"']
            if not default:
                spec.append("default-features = false")
            spec.append(f"features = [{feats}]")
            lines.append(f"{key} = {{ {', '.join(spec)} }}")
        lines.append("")
    return "\n".join(lines)


def write():
    """Pins until a fixed point: the pins' own build dependencies can bring in host units
    (serde_json's memchr) whose features then need a pin too."""
    PINS.write_text(pins_toml({}))
    pins = {}
    for _ in range(5):
        workspace = registry_features(unit_graph("test --release --workspace --no-run".split()))
        before = dict(pins)
        for _, args in builds():
            for k, features in registry_features(unit_graph(args.split())).items():
                if k in workspace and workspace[k] != features:
                    pins[k] = workspace[k] | pins.get(k, set())
        PINS.write_text(pins_toml(pins))
        if pins == before:
            break
    print(f"{PINS.relative_to(ROOT)}: {len(pins)} pins")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite the pins, then check")
    ap.add_argument("--check", action="store_true", help="only check (the default)")
    args = ap.parse_args()
    if args.write:
        write()
    sys.exit(1 if check() else 0)


if __name__ == "__main__":
    main()
