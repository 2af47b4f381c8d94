#!/usr/bin/env python3
"""Checks the layout rules of the workspace that no compiler or linter checks:

1. No module cycle inside any crate: module A naming an item of module B
   (`use crate::b::..`, `super::..`, `b::..` of a child) is an edge A -> B;
   the edges of every crate must form no cycle. Re-exports (`pub use`) are
   a facade, not a dependency, and `#[cfg(test)]` modules are left out (a
   test module naming its parent with `use super::*` is not part of the
   design).
2. The `swarm` binary's `main.rs` stays under 80 lines: it only dispatches.

(Function length is clippy's `too_many_lines`, set to 80 in clippy.toml.)

Usage: scripts/check-layout.py [--graph]   prints every crate's edges with --graph.
Exit code 0 when the rules hold, 1 with one line per broken rule otherwise.
"""

import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAIN_RS_LIMIT = 80


def crates():
    """(name, src dir) of every workspace member with a src/ folder."""
    members = re.search(r"members\s*=\s*\[([^\]]*)\]", open(os.path.join(ROOT, "Cargo.toml")).read())
    for m in re.findall(r'"([^"]+)"', members.group(1)):
        src = os.path.join(ROOT, m, "src")
        if os.path.isdir(src):
            yield m, src


def module_of(src, path):
    """`a::b` for src/a/b.rs or src/a/b/mod.rs; `` for lib.rs/main.rs."""
    rel = os.path.relpath(path, src)[:-3].split(os.sep)
    if rel[-1] in ("mod", "lib", "main"):
        rel = rel[:-1]
    return "::".join(rel)


def strip_literals(text):
    """The text with comments removed and string and char literals emptied."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            i = text.find("\n", i)
            i = n if i < 0 else i
        elif text.startswith("/*", i):
            i = text.find("*/", i + 2)
            i = n if i < 0 else i + 2
        elif c == "r" and re.match(r'r#*"', text[i:]) and not (i and (text[i - 1].isalnum() or text[i - 1] == "_")):
            hashes = re.match(r'r(#*)"', text[i:]).group(1)
            end = text.find('"' + hashes, i + len(hashes) + 2)
            i = n if end < 0 else end + 1 + len(hashes)
            out.append('""')
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            i = j + 1
            out.append('""')
        elif c == "'" and re.match(r"'(\\.[^']*|[^'\\])'", text[i:]):
            i += re.match(r"'(\\.[^']*|[^'\\])'", text[i:]).end()
            out.append("' '")
        else:
            out.append(c)
            i += 1
    return "".join(out)


def strip_tests_and_comments(text):
    """The text without comments, literals and `#[cfg(test)]` modules."""
    text = strip_literals(text)
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(pub\s+)?mod\s+\w+\s*\{", text):
        if m.start() < i:
            continue
        out.append(text[i:m.start()])
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        i = j
    out.append(text[i:])
    return "".join(out)


def resolve(current, path, modules):
    """The module that `path` (a `::` path as written in `current`) names."""
    parts = path.split("::")
    if parts[0] == "crate":
        base, rest = [], parts[1:]
    elif parts[0] in ("super", "self"):
        base = current.split("::") if current else []
        rest = parts
        while rest and rest[0] in ("super", "self"):
            if rest[0] == "super":
                base = base[:-1]
            rest = rest[1:]
    else:
        base = current.split("::") if current else []
        rest = parts
    best = None
    for k in range(len(rest) + 1):
        candidate = "::".join(base + rest[:k])
        if candidate in modules:
            best = candidate
    if parts[0] not in ("crate", "super", "self") and (best is None or best == current):
        return None  # an external crate or a local name
    return best


def edges_of(src):
    files = {}
    for dirpath, _, names in os.walk(src):
        for n in names:
            if n.endswith(".rs"):
                p = os.path.join(dirpath, n)
                files[module_of(src, p)] = p
    modules = set(files)
    edges = set()
    for mod, path in files.items():
        text = strip_tests_and_comments(open(path, encoding="utf-8").read())
        text = re.sub(r"pub(\([^)]*\))?\s+use\s[^;]*;", "", text)
        paths = []
        for use in re.findall(r"\buse\s+([^;]+);", text):
            flat = re.sub(r"\s+", "", use)
            m = re.match(r"^([\w:]*?)::?\{", flat)
            paths.append(m.group(1) if m else flat)
        paths += re.findall(r"\b((?:crate|super|self)(?:::\w+)+)", text)
        children = {m.split("::")[-1] for m in modules if m.rsplit("::", 1)[0] == mod and m != mod}
        if mod == "":
            children = {m for m in modules if m and "::" not in m}
        paths += [m for m in re.findall(r"\b(\w+)::\w", text) if m in children]
        for p in paths:
            target = resolve(mod, p.rstrip(":"), modules)
            if target is not None and target != mod:
                edges.add((mod, target))
    return modules, edges


def cycles(modules, edges):
    """Strongly connected components with more than one module (Tarjan)."""
    graph = {m: sorted(b for a, b in edges if a == m) for m in modules}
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

    for m in sorted(modules):
        if m not in index:
            visit(m)
    return out


def main():
    show = "--graph" in sys.argv[1:]
    problems = []
    for name, src in crates():
        modules, edges = edges_of(src)
        if show:
            print(f"{name}: " + ", ".join(f"{a or 'root'}->{b or 'root'}" for a, b in sorted(edges)))
        for comp in cycles(modules, edges):
            named = [m or "(crate root)" for m in comp]
            problems.append(f"{name}: module cycle among {', '.join(named)}")
    main_rs = os.path.join(ROOT, "deploy", "src", "main.rs")
    lines = sum(1 for _ in open(main_rs, encoding="utf-8"))
    if lines >= MAIN_RS_LIMIT:
        problems.append(f"deploy/src/main.rs has {lines} lines (limit: under {MAIN_RS_LIMIT})")
    for p in problems:
        print(p)
    if not problems:
        print("layout ok: no module cycle in any crate; main.rs under 80 lines", file=sys.stderr)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
