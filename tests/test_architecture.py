"""The package's import graph, read from the source (every import statement, in functions too):
the pure core imports nothing of cad, gui or FreeCAD, cad nothing of gui (nor the command line),
and no module imports itself through others; and core/ writes no files."""

import ast
import os

from conftest import ROOT

PACKAGE = os.path.join(ROOT, "ChopperWorkbench")
HOSTS = ("FreeCAD", "FreeCADGui", "Part", "Mesh", "MeshPart", "PySide", "PySide2", "PySide6")


def _modules():
    """{dotted name: path} of the package's modules."""
    found = {}
    for folder, _, files in os.walk(PACKAGE):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                dotted = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
                found[dotted[:-len(".__init__")] if dotted.endswith(".__init__") else dotted] = path
    return found


def _imports(name, path, modules):
    """(names of the package's modules ``name`` imports, top-level names of others)."""
    package = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    ours, others = set(), set()
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            if target.split(".")[0] != "ChopperWorkbench":
                others.add(target.split(".")[0])
            for candidate in [target] + [f"{target}.{a.name}" for a in node.names]:
                if candidate in modules and candidate != name:
                    ours.add(candidate)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in modules:
                    ours.add(alias.name)
                elif alias.name.split(".")[0] != "ChopperWorkbench":
                    others.add(alias.name.split(".")[0])
    return ours, others


def _cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def _graph():
    """{module: the package's modules it imports} for the whole package."""
    modules = _modules()
    return {name: _imports(name, path, modules)[0] for name, path in modules.items()}


def test_the_core_imports_no_host():
    modules = _modules()
    core = {n: p for n, p in modules.items() if n.startswith("ChopperWorkbench.core")}
    assert len(core) > 15                        # the walk found the package
    for name, path in core.items():
        ours, others = _imports(name, path, modules)
        assert not [m for m in ours if not m.startswith("ChopperWorkbench.core")], name
        assert not set(others) & set(HOSTS), (name, set(others) & set(HOSTS))


def test_cad_imports_no_gui():
    """The layers point down: gui → cad → core. The document layer gives objects their view
    providers through cad.views, which the GUI fills in."""
    upward = {name: sorted(m for m in ours if m.startswith(("ChopperWorkbench.gui",
                                                            "ChopperWorkbench.cli")))
              for name, ours in _graph().items() if name.startswith("ChopperWorkbench.cad")}
    assert {name: up for name, up in upward.items() if up} == {}


def test_the_package_has_no_import_cycle():
    graph = _graph()
    assert len(graph) > 40                       # the walk found the package
    assert _cycles(graph) == []


# What writes to the file system, by the call's dotted name (os.replace) or its last part
# (Path.write_text); open/fdopen only with a mode that writes.
WRITING_CALLS = {"os.replace", "os.rename", "os.remove", "os.unlink", "os.makedirs", "os.mkdir",
                 "os.rmdir"}
WRITING_METHODS = {"write_text", "write_bytes"}
WRITING_MODULES = ("shutil.", "tempfile.")
# The one exception: the search hands each step to its worker processes in a temporary file it
# removes after the step (process plumbing, never output).
SCRATCH = {("ChopperWorkbench.core.search", call)
           for call in ("tempfile.mkstemp", "os.fdopen", "os.remove")}


def _dotted(node):
    """'os.path.join' for the expression os.path.join, None for anything but names and dots."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    return ".".join([node.id] + parts[::-1]) if isinstance(node, ast.Name) else None


def _writing_mode(call):
    """Whether an open()/fdopen() call names a mode that writes, appends or creates."""
    mode = call.args[1] if len(call.args) > 1 else next(
        (k.value for k in call.keywords if k.arg == "mode"), None)
    if mode is None:
        return False                       # the default, "r"
    if not (isinstance(mode, ast.Constant) and isinstance(mode.value, str)):
        return True                        # a mode not known here: assume the worst
    return bool(set(mode.value) & set("wax+"))


def _file_writes(path):
    """[(line, call)] of the calls in the module at ``path`` that write files."""
    found = []
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read())):
        if not isinstance(node, ast.Call):
            continue
        name = _dotted(node.func) or ""
        method = node.func.attr if isinstance(node.func, ast.Attribute) else None
        if (name in ("open", "io.open", "os.fdopen") and _writing_mode(node)
                or name in WRITING_CALLS or name.startswith(WRITING_MODULES)
                or method in WRITING_METHODS):
            found.append((node.lineno, name or method))
    return found


def test_the_core_writes_no_files():
    """core/ is geometry and search: what it makes (3MF bytes, plates, the assembly sheet's
    text) the export layer (cad/) writes."""
    core = {n: p for n, p in _modules().items() if n.startswith("ChopperWorkbench.core")}
    writes = [(name, line, call) for name, path in core.items()
              for line, call in _file_writes(path) if (name, call) not in SCRATCH]
    assert writes == []


def test_the_file_write_finder_finds_writes(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("open(p, 'w')\nopen(p)\nopen(p, mode='ab')\nio.open(p, 'rb')\n"
                      "Path(p).write_text('x')\nos.replace(a, b)\nshutil.copy(a, b)\n"
                      "os.path.join(a, b)\nf.write(b)\n")
    assert _file_writes(module) == [(1, "open"), (3, "open"), (5, "write_text"),
                                    (6, "os.replace"), (7, "shutil.copy")]


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
