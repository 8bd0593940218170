#!/usr/bin/env python3
"""The `use crate::` edges between the files of each crate, and the import cycles among them.

    python3 scripts/crate_imports.py [crates/env crates/report ...]   (default: every crate)

An edge `a -> b` means a file of module `a` names `crate::b` (in a `use` or an inline path);
`#[cfg(test)]` modules count too, since a test that needs a sibling is still a dependency;
comments (doc links) do not.
`lib.rs` (the re-export surface) and `mod.rs`/`main.rs` are left out. Prints each crate's edges,
then its cycles (strongly connected components of more than one module); exits 1 if any crate has
one, so the check can run in CI.
"""
import pathlib
import re
import sys

EDGE = re.compile(r"\bcrate::([a-z_][a-z0-9_]*)")
# `use crate::{a, b::c}` groups.
GROUP = re.compile(r"use\s+crate::\{([^;]*)\}", re.S)


def edges_of(src: pathlib.Path) -> dict[str, set[str]]:
    files = [p for p in sorted(src.glob("*.rs")) if p.name not in ("lib.rs", "main.rs", "mod.rs")]
    mods = {p.stem for p in files}
    out: dict[str, set[str]] = {}
    for p in files:
        # Doc and line comments name modules without depending on them.
        text = re.sub(r"//[^\n]*", "", p.read_text())
        names = set(EDGE.findall(text))
        for g in GROUP.findall(text):
            names |= {re.split(r"[:\s{]", part.strip(), maxsplit=1)[0] for part in g.split(",") if part.strip()}
        out[p.stem] = {n for n in names if n in mods and n != p.stem}
    return out


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one node."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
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

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def main() -> int:
    root = pathlib.Path(__file__).resolve().parent.parent
    crates = [pathlib.Path(a) for a in sys.argv[1:]] or sorted((root / "crates").iterdir())
    bad = 0
    for c in crates:
        src = (c if c.is_absolute() else root / c) / "src"
        if not src.is_dir():
            continue
        g = edges_of(src)
        print(f"## {src.parent.name}")
        for a in sorted(g):
            if g[a]:
                print(f"  {a} -> {', '.join(sorted(g[a]))}")
        for comp in cycles(g):
            bad += 1
            print(f"  CYCLE: {' <-> '.join(comp)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
