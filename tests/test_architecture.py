"""The package's structure stays as docs/architecture.md draws it.

These tests read the source with ``ast`` (nothing is imported): every package imports only
what its floor may import, no module imports another's private names, there are no import
circles, library code never switches the matplotlib backend, long functions say why they are
long, no module is over 700 lines and no package holds more than a quarter of the library.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "qvsym"

#: What each floor may import directly, besides its own modules and the base modules; a floor
#: may import everything these may (the closure is taken below). The stages of the data flow
#: (model -> codegen -> hb -> time -> dynamics -> sweep) are a line; the capabilities built on
#: the harmonic-balance core (locus, modal, vehicle) are side rooms that import the core and
#: never the other way round; ``plotting`` stands apart: it may import any floor (for labels
#: and constants), and the floors call it only lazily, inside a plot method, so no solver
#: imports matplotlib.
MAY_IMPORT = {
    "base": set(),
    "model": {"base"},
    "codegen": {"model"},
    "piecewise": {"codegen"},
    "hb": {"codegen", "piecewise"},
    "time": {"hb"},
    "dynamics": {"time"},
    "sweep": {"dynamics"},
    "locus": {"hb"},
    "modal": {"hb"},
    "road": {"base"},
    "quasiperiodic": {"hb"},
    "vehicle": {"sweep", "modal", "road"},
    "studies": {"sweep", "locus", "modal", "vehicle", "quasiperiodic"},
    "steady_states": {"hb"},
    "front": {"studies", "steady_states"},
}

#: The floor of each top-level name under qvsym/ (a package is its own floor unless named here).
FLOOR_OF = {"errors": "base", "atomic": "base", "results": "base", "labelled": "base", "": "base",
            "__main__": "front", "cli": "front", "bench": "front", "plotting": "plotting", "generated": "codegen"}


def _below(floor, seen=None):
    """Every floor reachable from ``floor`` along MAY_IMPORT (not ``floor`` itself unless in a circle)."""
    seen = set() if seen is None else seen
    for below in MAY_IMPORT[floor]:
        if below not in seen:
            seen.add(below)
            _below(below, seen)
    return seen


ALLOWED = {floor: _below(floor) | {"base"} for floor in MAY_IMPORT}

#: functions longer than this many lines need a ``# long: <reason>`` comment on or above their def
MAX_FUNCTION_LINES = 100
#: no module is longer than this (no exception comment: split it along a seam a reader can name)
MAX_MODULE_LINES = 700
#: no package holds more than this share of the library's lines
MAX_PACKAGE_SHARE = 0.25


def _modules():
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        out[name] = (path, ast.parse(path.read_text(), filename=str(path)), path.name == "__init__.py")
    return out


MODULES = _modules()


def _resolve(module, node, is_package):
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module):
    """(imported qvsym module, names, line) for every import statement, lazy ones included."""
    path, tree, is_package = MODULES[module]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(module, node, is_package)
            if target == "qvsym" or target.startswith("qvsym."):
                names = [a.name for a in node.names]
                # ``from qvsym.hb import curve`` imports the module qvsym.hb.curve
                subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
                for s in subs:
                    found.append((s, [], node.lineno))
                rest = [n for n in names if f"{target}.{n}" not in MODULES]
                if rest or not subs:
                    found.append((target, rest, node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "qvsym" or a.name.startswith("qvsym."):
                    found.append((a.name, [], node.lineno))
    return found


def _floor(module):
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else ""
    return FLOOR_OF.get(key, key if key in MAY_IMPORT else None)


def test_every_module_has_a_floor():
    missing = [m for m in MODULES if _floor(m) is None]
    assert not missing, f"modules outside the declared floors (add them to MAY_IMPORT and docs/architecture.md): {missing}"


def test_the_floors_form_no_circle():
    for floor in MAY_IMPORT:
        assert floor not in _below(floor), f"{floor} may import itself through {sorted(_below(floor))}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not m.startswith("qvsym.generated")))
def test_imports_point_down(module):
    mine = _floor(module)
    bad = []
    for target, _, line in _imports(module):
        theirs = _floor(target)
        if target == "qvsym" or theirs == mine or mine == "plotting" or theirs == "plotting":
            continue
        if theirs not in ALLOWED[mine]:
            bad.append(f"line {line}: {mine} imports {target} ({theirs}), which {mine} may not import "
                       f"(it may import {', '.join(sorted(ALLOWED[mine]))})")
    assert not bad, f"{module}: " + "; ".join(bad)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if not m.startswith("qvsym.generated")))
def test_no_private_names_across_modules(module):
    bad = [f"line {line}: {n} from {target}" for target, names, line in _imports(module)
           for n in names if n.startswith("_") and not n.startswith("__") and target != module]
    assert not bad, f"{module} imports private names of other modules: {bad}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _floor(m) not in ("plotting", "front")))
def test_plotting_is_imported_only_inside_functions(module):
    tree = MODULES[module][1]
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    bad = [n.lineno for n in top if "plotting" in ((n.module or "") if isinstance(n, ast.ImportFrom)
                                                   else " ".join(a.name for a in n.names))]
    assert not bad, f"{module} imports qvsym.plotting at module level (lines {bad}); import it inside plot()"


def test_no_import_circles():
    graph = {m: {t for t, _, _ in _imports(m) if t in MODULES and t != m and t != "qvsym"} for m in MODULES}
    state, stack, circles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                circles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


def test_the_graph_walker_sees_imports():
    """The checks above would pass vacuously if the walker found nothing."""
    targets = {t for t, _, _ in _imports("qvsym.hb.continuation")}
    assert "qvsym.hb.branch" in targets and "qvsym.hb.detection" in targets
    assert _floor("qvsym.hb.continuation") == "hb" and _floor("qvsym.cli.frc") == "front"
    assert _floor("qvsym.locus.loci") == "locus" and _floor("qvsym.vehicle.comfort") == "vehicle"
    # the side rooms import the core, never the other way round, and not each other
    assert "hb" in ALLOWED["locus"] and "locus" not in ALLOWED["hb"] and "modal" not in ALLOWED["locus"]
    assert "sweep" in ALLOWED["vehicle"] and "vehicle" not in ALLOWED["sweep"]


def test_library_never_switches_the_matplotlib_backend():
    bad = []
    for module, (path, tree, _) in MODULES.items():
        if module.startswith(("qvsym.cli", "qvsym.generated")) or module == "qvsym.__main__":
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "use" \
                    and isinstance(node.func.value, ast.Name) and node.func.value.id == "matplotlib":
                bad.append(f"{module}:{node.lineno}")
    assert not bad, f"matplotlib.use(...) in library code: {bad}"


def test_solver_modules_do_not_import_matplotlib_at_module_level():
    bad = []
    for module, (path, tree, _) in MODULES.items():
        if _floor(module) in ("plotting", "front", "studies"):
            continue
        for node in tree.body:
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            if any(n.split(".")[0] == "matplotlib" for n in names):
                bad.append(f"{module}:{node.lineno}")
    assert not bad, f"module-level matplotlib imports outside plotting/: {bad}"


def test_long_functions_say_why():
    bad = []
    for module, (path, tree, _) in MODULES.items():
        if module.startswith("qvsym.generated"):
            continue
        lines = path.read_text().splitlines()
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                context = " ".join(lines[max(0, first - 3):node.lineno])
                if length > MAX_FUNCTION_LINES and "# long:" not in context:
                    bad.append(f"{module}.{node.name} ({length} lines)")
    assert not bad, (f"functions over {MAX_FUNCTION_LINES} lines without a '# long: <reason>' comment "
                     f"on or above the def: {bad}")


def _library_modules():
    return {m: v for m, v in MODULES.items() if not m.startswith("qvsym.generated")}


def test_no_module_is_over_700_lines():
    long = {m: len(path.read_text().splitlines()) for m, (path, _, _) in _library_modules().items()}
    bad = sorted(f"{m} ({n} lines)" for m, n in long.items() if n > MAX_MODULE_LINES)
    assert not bad, f"modules over {MAX_MODULE_LINES} lines (split them along a seam a reader can name): {bad}"


def test_no_package_holds_more_than_a_quarter_of_the_library():
    lines = {}
    for m, (path, _, _) in _library_modules().items():
        parts = m.split(".")
        key = parts[1] if len(parts) > 2 or (len(parts) == 2 and MODULES[m][2]) else "(base)"
        lines[key] = lines.get(key, 0) + len(path.read_text().splitlines())
    total = sum(lines.values())
    bad = {k: f"{n / total:.1%}" for k, n in lines.items() if n > MAX_PACKAGE_SHARE * total}
    assert total > 10000 and len(lines) > 10, (total, lines)   # the walker saw the library
    assert not bad, f"packages over {MAX_PACKAGE_SHARE:.0%} of the library's {total} lines: {bad}"


#: lists a handler may note what it skipped in: a result's messages and their kin (``x.append``,
#: ``x.extend``, ``x.add``, ``x.insert`` or ``x += ...`` where x is, or ends in, one of these names)
RECORD_LISTS = {"messages", "notes", "warnings", "reasons", "rejected", "skipped"}
#: fields of a result a handler may set to say what happened (``x.status = ...``)
RECORD_FIELDS = {"status", "message", "error"}
#: the comment an except that neither re-raises nor records carries on its own line, with a reason
FALLBACK = "# fallback:"


def _terminal_name(node):
    """``messages`` for ``messages``, ``self.messages``, ``result.notes.messages``; else None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


def _records(handler, front):
    """True when the body of ``handler`` re-raises, or records what it skipped.

    Records: appends to (or extends, adds to, ``+=``) a list named in RECORD_LISTS; sets an
    attribute named in RECORD_FIELDS; calls a recording helper (a function whose name starts
    with ``record``); or, in the command line (``front``), prints to ``sys.stderr`` (the
    command line's message to its user). Logging does not count: a log line is not in the result.
    """
    for node in (n for stmt in handler.body for n in ast.walk(stmt)):
        if isinstance(node, ast.Raise):
            return True
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and f.attr in ("append", "extend", "add", "insert") \
                    and _terminal_name(f.value) in RECORD_LISTS:
                return True
            name = _terminal_name(f)
            if name and name.lstrip("_").startswith("record"):
                return True
            if front and name == "print" and any(
                    k.arg == "file" and isinstance(k.value, ast.Attribute) and k.value.attr == "stderr"
                    for k in node.keywords):
                return True
        if isinstance(node, ast.AugAssign) and _terminal_name(node.target) in RECORD_LISTS:
            return True
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Attribute) and t.attr in RECORD_FIELDS for t in targets):
                return True
    return False


def _silent_excepts(tree, lines, front):
    """``(line, text)`` of every except in ``tree`` that neither records nor says why it falls back."""
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ExceptHandler) and not _records(node, front):
            text = lines[node.lineno - 1]
            reason = text.partition(FALLBACK)[2].strip()
            if len(reason.split()) < 3:   # a reason a reviewer can judge, not a bare tag
                bad.append((node.lineno, text.strip()))
    return bad


def test_the_except_rule_tells_recording_from_silence():
    """The rule below would pass vacuously if it counted every handler as recording."""
    src = '''
try:
    f()
except ValueError:
    pass
try:
    f()
except ValueError as exc:
    result.messages.append(f"skipped: {exc}")
try:
    f()
except ValueError:
    raise InputError("bad")
try:
    f()
except ValueError:   # fallback: a missing cache costs one compilation, nothing else
    pass
try:
    f()
except ValueError:   # fallback:
    pass
try:
    f()
except ValueError:
    log.warning("dropped")
try:
    f()
except ValueError:
    print("dropped", file=sys.stderr)
'''
    lines = src.splitlines()
    tree = ast.parse(src)
    assert [line for line, _ in _silent_excepts(tree, lines, front=False)] == [4, 20, 24, 28]
    assert [line for line, _ in _silent_excepts(tree, lines, front=True)] == [4, 20, 24]


def test_every_except_records_or_says_why_it_falls_back():
    """No silent fallback: an ``except`` that does not re-raise records what was skipped in the
    result's status/messages (see :func:`_records` for what counts), or carries
    ``# fallback: <reason>`` on the except line for a reviewer to judge."""
    bad, seen = [], 0
    for module, (path, tree, _) in _library_modules().items():
        lines = path.read_text().splitlines()
        seen += sum(isinstance(n, ast.ExceptHandler) for n in ast.walk(tree))
        bad += [f"{module}:{line}: {text}" for line, text in _silent_excepts(tree, lines, _floor(module) == "front")]
    assert seen > 30   # the walker saw the library's handlers
    assert not bad, ("excepts that neither re-raise, record what they skipped (RECORD_LISTS, RECORD_FIELDS, "
                     f"a record* helper) nor carry '{FALLBACK} <reason>' on the except line:\n" + "\n".join(bad))
