"""Check the package for import cycles: statically (the graph of module-level imports) and by
importing every module of ``fasttrack`` (but ``__main__``, which runs the CLI) alone in a fresh
interpreter.

    python tools/import_cycles.py            # both checks; exit 1 on a cycle or a failed import
    python tools/import_cycles.py --static   # the graph only (fast)

The static graph has an edge A → B for every ``import`` / ``from ... import`` at the top level of
module A (function-level imports are not part of it: they run after every module has loaded),
including the packages a module's import loads first. A cycle is a strongly connected component
of more than one module.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "fasttrack"


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PKG.rglob("*.py")) if "__pycache__" not in p.parts}


def _resolve(mod: str, is_pkg: bool, level: int, name: str | None) -> str:
    if level == 0:
        return name or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[:len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _top_level_imports(tree: ast.Module):
    """Import statements that run when the module is imported (not inside a def or class body's defs)."""
    stack = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            for field in ("body", "orelse", "finalbody", "handlers"):
                for child in getattr(node, field, []) or []:
                    stack.extend(child.body if isinstance(child, ast.ExceptHandler) else [child])
        elif isinstance(node, ast.ClassDef):
            stack.extend(n for n in node.body if isinstance(n, (ast.Import, ast.ImportFrom)))


def graph() -> dict[str, set[str]]:
    mods = modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}

    def add(src: str, target: str):
        # importing a.b.c loads a, a.b, a.b.c (each one that is a module of ours)
        parts = target.split(".")
        for i in range(1, len(parts) + 1):
            t = ".".join(parts[:i])
            # a module's own packages are loaded before it and are not its imports
            if t in mods and t != src and not src.startswith(t + "."):
                edges[src].add(t)

    for m, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        for node in _top_level_imports(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    add(m, a.name)
            else:
                base = _resolve(m, is_pkg, node.level, node.module)
                add(m, base)
                for a in node.names:
                    if f"{base}.{a.name}" in mods:
                        add(m, f"{base}.{a.name}")
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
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
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _import_alone(mod: str) -> tuple[str, int, str]:
    r = subprocess.run([sys.executable, "-c", f"import {mod}"], cwd=ROOT, capture_output=True, text=True)
    lines = (r.stderr.strip() or f"exit code {r.returncode}").splitlines()
    return mod, r.returncode, lines[-1] if r.returncode else ""


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    edges = graph()
    found = cycles(edges)
    for comp in found:
        print("import cycle:", " ↔ ".join(comp))
    print(f"static: {len(edges)} modules, {sum(map(len, edges.values()))} module-level imports, "
          f"{len(found)} cycle(s)")
    bad = []
    if "--static" not in argv:
        alone = sorted(m for m in edges if not m.endswith("__main__"))   # importing __main__ runs the CLI
        with ThreadPoolExecutor(max_workers=2) as pool:
            for mod, rc, err in pool.map(_import_alone, alone):
                if rc:
                    bad.append(mod)
                    print(f"import {mod}: {err}")
        print(f"fresh interpreters: {len(alone) - len(bad)}/{len(alone)} modules import alone")
    return 1 if found or bad else 0


if __name__ == "__main__":
    sys.exit(main())
