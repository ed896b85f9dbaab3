"""The architecture rules of the source tree, checked from the source text with ``ast``.

Nothing of backsim is imported: each rule is a function of the sources (relative path
under ``src/`` -> text) returning the places that break it, so that the rule itself can be
tested on small planted examples and the message names every place to fix.

The rules (issue 11, "one clean house"):

- no module imports a private name (one leading underscore, not a dunder) of another
  module, nor reads ``module._name`` of an imported backsim module;
- the layers depend one way, ``cli -> studies -> fmi -> simulate -> compiler -> model``, the
  library beside the model and on top of it, and ``errors``, ``units``, ``io``,
  ``interrupts``, ``resources``, ``formatting`` beneath all (the top-level
  ``backsim/__init__.py`` is the public facade, exempt);
- no block of six or more lines repeats anywhere in ``src/``;
- no module raises a builtin exception class (``raise ValueError(...)``): every error
  the product raises is a ``backsim.errors.BacksimError`` (a subclass may keep the builtin
  base beside it). ``NotImplementedError`` (an abstract method) and ``AssertionError`` (an
  internal invariant) are allowed, as is a re-raise (``raise``, ``raise err``).
"""

from __future__ import annotations

import ast
import builtins
import functools
import re
import string
from collections import defaultdict
from collections.abc import Iterator, Mapping
from pathlib import Path

from conftest import ROOT

SRC = ROOT / "src"
PACKAGE = "backsim"

#: The layers from the bottom up; a module may import only from its own layer and
#: the ones listed before it, except where ALLOWED says otherwise.
LAYERS: dict[str, int] = {
    "errors": 0,
    "units": 0,
    "io": 0,
    "interrupts": 0,
    "resources": 0,
    "formatting": 0,
    "model": 1,
    "library": 2,
    "compiler": 3,
    "simulate": 4,
    "fmi": 5,
    "studies": 6,
    "cli": 7,
}
#: The layers beneath all import no layer but their own kind.
BASE = frozenset(name for name, rank in LAYERS.items() if rank == 0)
#: A repeated block is this many lines or more.
BLOCK = 6
#: The builtin exception classes a module may raise: an abstract method, an internal
#: invariant, and the ends of an iteration.
ALLOWED_BUILTIN_RAISES = frozenset(
    {"NotImplementedError", "AssertionError", "StopIteration", "GeneratorExit"}
)


def read_sources(root: Path = SRC) -> dict[str, str]:
    """Every ``.py`` file under ``root``, by its path relative to ``root`` (posix)."""
    return {
        p.relative_to(root).as_posix(): p.read_text(encoding="utf-8")
        for p in sorted(root.rglob("*.py"))
    }


def module_name(path: str) -> str:
    """``backsim/compiler/blt.py`` -> ``backsim.compiler.blt``; a package's
    ``__init__.py`` is the package."""
    parts = path.removesuffix(".py").split("/")
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@functools.cache
def _parse(path: str, text: str) -> ast.Module:
    """The syntax tree of a source (parsed once for all the rules)."""
    return ast.parse(text, filename=path)


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _imports(path: str, tree: ast.Module) -> Iterator[tuple[int, str, str | None]]:
    """``(line, module, name)`` for each import in ``tree`` (also inside functions):
    ``name`` is None for ``import a.b``; relative imports are resolved."""
    package = module_name(path).split(".")
    if not path.endswith("__init__.py"):
        package.pop()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                yield node.lineno, module, alias.name


def _backsim_modules(sources: Mapping[str, str]) -> set[str]:
    return {module_name(p) for p in sources}


def _module_aliases(path: str, tree: ast.Module, modules: set[str]) -> dict[str, str]:
    """Local names bound to a backsim module by an import in ``tree``."""
    bound: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] != PACKAGE:
                    continue
                if alias.asname:
                    bound[alias.asname] = alias.name
                else:
                    bound[alias.name.split(".")[0]] = alias.name.split(".")[0]
    for _, module, name in _imports(path, tree):
        if name is not None and f"{module}.{name}" in modules:
            bound[name] = f"{module}.{name}"
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if alias.asname and alias.name in bound:
                    bound[alias.asname] = bound.pop(alias.name)
    return bound


def _dotted(node: ast.expr) -> str | None:
    """``a.b.c`` of a chain of attribute reads on a name, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


def private_uses(sources: Mapping[str, str]) -> list[str]:
    """Places where a module imports a private name of another module or reads
    ``module._name`` of an imported backsim module (``path:line: what``)."""
    modules = _backsim_modules(sources)
    found = []
    for path, text in sources.items():
        tree = _parse(path, text)
        this = module_name(path)
        for line, module, name in _imports(path, tree):
            if module.split(".")[0] != PACKAGE or module == this:
                continue
            dotted = module if name is None else f"{module}.{name}"
            private = [p for p in dotted.split(".") if _is_private(p)]
            if private:
                found.append(f"{path}:{line}: imports {private[-1]} from {module}")
        aliases = _module_aliases(path, tree, modules)
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and _is_private(node.attr)):
                continue
            owner = _dotted(node.value)
            if owner is None or owner.split(".")[0] not in aliases:
                continue
            head, _, rest = owner.partition(".")
            target = ".".join(filter(None, [aliases[head], rest]))
            if target in modules and target != this:
                found.append(f"{path}:{node.lineno}: reads {target}.{node.attr}")
    return found


def layer_of(module: str) -> str | None:
    """The layer of a backsim module (its first name below the package); None for the
    facade ``backsim`` itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _may_import(importer: str, imported: str) -> bool:
    if importer == imported:
        return True
    if importer in BASE:
        return imported in BASE
    if importer == "model" and imported == "library":
        return False
    return LAYERS[imported] <= LAYERS[importer]


def layer_violations(sources: Mapping[str, str]) -> list[str]:
    """Imports that run from a lower layer to a higher one, of a module outside every
    layer, or of the facade ``backsim`` from inside the package (``path:line: what``)."""
    modules = _backsim_modules(sources)
    found = []
    for path, text in sources.items():
        this = module_name(path)
        if this == PACKAGE:
            continue  # the public facade imports from every layer
        importer = layer_of(this)
        if importer not in LAYERS:
            found.append(f"{path}: backsim.{importer} belongs to no layer (add it to LAYERS)")
            continue
        tree = _parse(path, text)
        for line, module, name in _imports(path, tree):
            if module.split(".")[0] != PACKAGE:
                continue
            target = module
            if module == PACKAGE and name is not None and f"{module}.{name}" in modules:
                target = f"{module}.{name}"  # from backsim import units: a module
            imported = layer_of(target)
            if imported is None and name is not None and name.startswith("__"):
                continue  # the package's metadata (__version__)
            if imported is None:
                found.append(
                    f"{path}:{line}: {importer} imports {name or PACKAGE} from the facade "
                    "backsim (import it from the module that defines it)"
                )
            elif imported not in LAYERS:
                found.append(f"{path}:{line}: {target} belongs to no layer")
            elif not _may_import(importer, imported):
                found.append(f"{path}:{line}: {importer} imports {target} (layer {imported})")
    return found


_PUNCTUATION = set(string.punctuation) | {" "}
_QUOTE = re.compile(r"^[rRbBuU]?('''|\"\"\")$")


def _skipped_lines(tree: ast.Module) -> set[int]:
    """Lines of import statements and of ``__all__`` lists."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        skip = isinstance(node, (ast.Import, ast.ImportFrom))
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            skip = any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets)
        if skip:
            skipped.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    return skipped


def significant_lines(text: str) -> list[tuple[int, str]]:
    """``(line number, stripped text)`` of the lines that count for repeats: not blank,
    not only punctuation (``)``, ``],``, a bare docstring quote), not an import or an
    ``__all__`` list."""
    skipped = _skipped_lines(_parse("", text))
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or number in skipped or _QUOTE.match(stripped):
            continue
        if set(stripped) <= _PUNCTUATION:
            continue
        out.append((number, stripped))
    return out


def repeated_blocks(sources: Mapping[str, str], size: int = BLOCK) -> list[str]:
    """Blocks of ``size`` or more significant lines that appear twice or more, each as
    ``path:first-last ~ path:first-last`` (the longest run of each pair of places)."""
    lines = {path: significant_lines(text) for path, text in sources.items()}
    where: dict[tuple[str, ...], list[tuple[str, int]]] = defaultdict(list)
    for path, sig in lines.items():
        for k in range(len(sig) - size + 1):
            where[tuple(s for _, s in sig[k : k + size])].append((path, k))
    # Pairs of window starts with the same text, not overlapping themselves.
    pairs: set[tuple[str, int, str, int]] = set()
    for places in where.values():
        for a in range(len(places)):
            for b in range(a + 1, len(places)):
                (pa, ka), (pb, kb) = places[a], places[b]
                if pa != pb or abs(ka - kb) >= size:
                    pairs.add((pa, ka, pb, kb))
    found = []
    for pa, ka, pb, kb in sorted(pairs):
        if (pa, ka - 1, pb, kb - 1) in pairs:
            continue  # inside a longer run, reported from its start
        n = 1
        while (pa, ka + n, pb, kb + n) in pairs:
            n += 1
        end = n + size - 2
        sa, sb = lines[pa], lines[pb]
        found.append(f"{pa}:{sa[ka][0]}-{sa[ka + end][0]} ~ {pb}:{sb[kb][0]}-{sb[kb + end][0]}")
    return found


def _builtin_exception(name: str) -> bool:
    value = getattr(builtins, name, None)
    return isinstance(value, type) and issubclass(value, BaseException)


def builtin_raises(sources: Mapping[str, str]) -> list[str]:
    """``raise X(...)`` or ``raise X`` of a builtin exception class ``X`` outside
    :data:`ALLOWED_BUILTIN_RAISES`, as ``path:line: raises X``."""
    found = []
    for path, text in sources.items():
        for node in ast.walk(_parse(path, text)):
            if not isinstance(node, ast.Raise) or node.exc is None:
                continue
            target = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if not isinstance(target, ast.Name) or target.id in ALLOWED_BUILTIN_RAISES:
                continue
            if _builtin_exception(target.id):
                found.append((path, node.lineno, target.id))
    return [f"{path}:{line}: raises {name}" for path, line, name in sorted(found)]


# -- the rules on the source tree ------------------------------------------------------


def test_no_private_names_across_modules():
    found = private_uses(read_sources())
    assert not found, "private names used outside their module:\n" + "\n".join(found)


def test_layers_depend_one_way():
    found = layer_violations(read_sources())
    assert not found, "imports against the layers:\n" + "\n".join(found)


def test_no_repeated_blocks():
    found = repeated_blocks(read_sources())
    assert not found, f"blocks of {BLOCK}+ lines that repeat:\n" + "\n".join(found)


def test_no_builtin_exceptions_raised():
    found = builtin_raises(read_sources())
    assert not found, (
        "builtin exceptions raised (raise a backsim.errors.BacksimError subclass that keeps "
        "the builtin base, e.g. class XError(BacksimError, ValueError)):\n" + "\n".join(found)
    )


# -- the checkers on planted violations ------------------------------------------------


def test_private_import_is_found():
    sources = {
        "backsim/model/a.py": "_hidden = 1\npublic = 2\n",
        "backsim/compiler/b.py": "from backsim.model.a import _hidden, public\n",
        "backsim/compiler/c.py": "from ..model.a import _hidden as h\n",
        "backsim/compiler/d.py": "from backsim.model.a import __doc__, public\n",
    }
    found = private_uses(sources)
    assert found == [
        "backsim/compiler/b.py:1: imports _hidden from backsim.model.a",
        "backsim/compiler/c.py:1: imports _hidden from backsim.model.a",
    ]


def test_private_attribute_of_a_module_is_found():
    sources = {
        "backsim/model/__init__.py": "",
        "backsim/model/a.py": "_hidden = 1\n",
        "backsim/compiler/b.py": "from backsim.model import a\nx = a._hidden\n",
        "backsim/compiler/c.py": "import backsim.model.a as m\ndef f():\n    return m._hidden\n",
        "backsim/compiler/d.py": "import backsim.model.a\ny = backsim.model.a._hidden\n",
        # A private attribute of an object, not of a module: allowed.
        "backsim/compiler/e.py": "from backsim.model.a import thing\nz = thing._cache\n",
        # Its own private names: allowed.
        "backsim/compiler/f.py": "_own = 1\nimport backsim.compiler.f as me\nw = me._own\n",
    }
    assert private_uses(sources) == [
        "backsim/compiler/b.py:2: reads backsim.model.a._hidden",
        "backsim/compiler/c.py:3: reads backsim.model.a._hidden",
        "backsim/compiler/d.py:2: reads backsim.model.a._hidden",
    ]


def test_import_against_the_layers_is_found():
    sources = {
        "backsim/__init__.py": "from backsim.cli import main\n",  # the facade: exempt
        "backsim/errors.py": "from backsim.units import ureg\n",  # base to base: fine
        "backsim/units.py": "from backsim.model import Variable\n",
        "backsim/model/a.py": "from backsim.library.pipes import Pipe\n",
        "backsim/library/pipes.py": "from backsim.model import a\nimport backsim.errors\n",
        "backsim/compiler/b.py": "def f():\n    from backsim.simulate import run\n",
        "backsim/simulate/c.py": "from ..studies import case\n",
        "backsim/studies/d.py": "from backsim import Model\nfrom backsim import units, __version__",
        "backsim/cli/e.py": "from backsim.studies import d\nfrom backsim.compiler import b\n",
        "backsim/tools/f.py": "",
    }
    assert layer_violations(sources) == [
        "backsim/units.py:1: units imports backsim.model (layer model)",
        "backsim/model/a.py:1: model imports backsim.library.pipes (layer library)",
        "backsim/compiler/b.py:2: compiler imports backsim.simulate (layer simulate)",
        "backsim/simulate/c.py:1: simulate imports backsim.studies (layer studies)",
        "backsim/studies/d.py:1: studies imports Model from the facade backsim "
        "(import it from the module that defines it)",
        "backsim/tools/f.py: backsim.tools belongs to no layer (add it to LAYERS)",
    ]


def test_repeated_block_is_found_across_files_and_within_one():
    block = "\n".join(f"value_{k} = compute({k})" for k in range(6)) + "\n"
    sources = {
        "backsim/a.py": "import os\n\n" + block,
        # Indented differently, with a blank line and a lone bracket in between.
        "backsim/b.py": "def f():\n"
        + "".join(f"    {line}\n" for line in block.splitlines()[:3])
        + "\n    ...\n"
        + "".join(f"    {line}\n" for line in block.splitlines()[3:])
        + "    return 1\n",
        "backsim/c.py": block + "x = 1\n" + block,
    }
    assert repeated_blocks(sources) == [
        "backsim/a.py:3-8 ~ backsim/b.py:2-9",
        "backsim/a.py:3-8 ~ backsim/c.py:1-6",
        "backsim/a.py:3-8 ~ backsim/c.py:8-13",
        "backsim/b.py:2-9 ~ backsim/c.py:1-6",
        "backsim/b.py:2-9 ~ backsim/c.py:8-13",
        "backsim/c.py:1-6 ~ backsim/c.py:8-13",
    ]


def test_repeated_blocks_ignore_short_runs_imports_and_all():
    five = "\n".join(f"value_{k} = compute({k})" for k in range(5)) + "\n"
    imports = "from backsim.model import (\n" + "".join(f"    n{k},\n" for k in range(8))
    imports += ")\n"
    listing = "__all__ = [\n" + "".join(f'    "n{k}",\n' for k in range(8)) + "]\n"
    sources = {
        "backsim/a.py": imports + listing + five + "a = 1\n",
        "backsim/b.py": imports + listing + five + "b = 2\n",
    }
    assert repeated_blocks(sources) == []
    # One line more makes it a block: the longest run is reported once.
    six = five + "value_5 = compute(5)\n"
    seven = six + "value_6 = compute(6)\n"
    assert repeated_blocks({"backsim/a.py": seven, "backsim/b.py": "x = 0\n" + seven}) == [
        "backsim/a.py:1-7 ~ backsim/b.py:2-8"
    ]


def test_module_names_and_relative_imports():
    assert module_name("backsim/compiler/__init__.py") == "backsim.compiler"
    assert module_name("backsim/compiler/blt.py") == "backsim.compiler.blt"
    tree = ast.parse("from . import x\nfrom ..model import y\nfrom .blt import z\n")
    assert list(_imports("backsim/compiler/ir.py", tree)) == [
        (1, "backsim.compiler", "x"),
        (2, "backsim.model", "y"),
        (3, "backsim.compiler.blt", "z"),
    ]
    package_import = next(_imports("backsim/compiler/__init__.py", tree))
    assert package_import == (1, "backsim.compiler", "x")


def test_builtin_raise_is_found():
    sources = {
        "backsim/a.py": "def f(x):\n    if x:\n        raise ValueError(f'bad {x}')\n",
        "backsim/b.py": "def g():\n    raise KeyError\n",
        "backsim/c.py": "def h():\n    try:\n        pass\n    except OSError as err:\n"
        "        raise RuntimeError('no') from err\n",
        # Allowed: an abstract method, an invariant, re-raises, a BacksimError subclass.
        "backsim/d.py": "def i():\n    raise NotImplementedError\n"
        "def j():\n    raise AssertionError('unreachable')\n"
        "def k():\n    try:\n        pass\n    except OSError as err:\n        raise err\n"
        "def l():\n    try:\n        pass\n    except OSError:\n        raise\n"
        "def m():\n    raise CaseError('x') from None\n",
    }
    assert builtin_raises(sources) == [
        "backsim/a.py:3: raises ValueError",
        "backsim/b.py:2: raises KeyError",
        "backsim/c.py:5: raises RuntimeError",
    ]
