"""A fingerprint of what code *does*, not of how its text looks.

Databases and finished parts record the fingerprint of the modules that computed them;
when it changes they are recomputed.  Hashing the source text would discard an
overnight run's finished parts for an edited comment, so the fingerprint hashes each
module's abstract syntax tree with its docstrings removed: comments, docstrings,
blank lines and formatting do not count, any change to a statement does.

Which modules count is not a hand-kept list: a stage names its entry modules and
:func:`import_closure` follows their ``import`` statements (function-level ones included)
through the package, so a module that a stage starts to import counts from then on.

Parsing and dumping the syntax trees of the package's modules costs about 1.5-2 s of CPU,
which every fresh process (each ``sweep`` command, each test that runs one) used to pay.
What a file's text gives (its syntax-tree fingerprint and the modules it imports) is
therefore also kept on disk, in ``sweep/__pycache__/fingerprints.TAG.json`` next to Python's
own byte-code cache (or the file the environment variable ``SWEEP_FINGERPRINT_CACHE`` names),
keyed by the sha256 of the file's bytes and the interpreter's cache tag
(``ast.dump`` may change between Python versions).  A key made of the content itself cannot
go stale: an edited file has another key.  The file is only a cache: when it is missing,
unreadable, corrupt or cannot be written, everything is computed from the sources as before.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import sys
import threading
import uuid
from collections.abc import Iterable, Iterator
from functools import lru_cache
from pathlib import Path

__all__ = ["code_fingerprint", "import_closure", "module_fingerprint"]

_ROOT = Path(__file__).resolve().parent


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (
                body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                node.body = body[1:] or [ast.Pass()]
    return tree


@lru_cache(maxsize=512)
def _file_fingerprint(path: str, mtime_ns: int, size: int) -> str:
    return _source_facts(path, mtime_ns, size, "")[0]


class _DiskCache:
    """What each file's bytes give (:func:`_source_facts`), by content, across processes:
    ``{sha256 of the bytes: [fingerprint, {dotted name: [imports]}]}`` in one JSON file,
    read once per process and written back (atomically, under a new temporary name per
    write) when this process added entries.  Lost updates between processes writing at
    once only cost a recomputation; past ``LIMIT`` entries the oldest half is dropped."""

    LIMIT = 4096

    def __init__(self, path: Path):
        self.path = path
        self.entries: dict[str, list] | None = None
        self.added = 0
        self.lock = threading.Lock()

    def _load(self) -> dict[str, list]:
        if self.entries is None:
            try:
                data = json.loads(self.path.read_text(encoding="utf-8"))
                self.entries = data if isinstance(data, dict) else {}
            except (OSError, ValueError):
                self.entries = {}
        return self.entries

    def get(self, digest: str, dotted: str) -> tuple[str, tuple[str, ...]] | None:
        """(fingerprint, imports of module ``dotted``; () when ``dotted`` is "") or None."""
        with self.lock:
            v = self._load().get(digest)
        if not (isinstance(v, list) and len(v) == 2 and isinstance(v[0], str) and isinstance(v[1], dict)):
            return None
        if not dotted:
            return v[0], ()
        imports = v[1].get(dotted)
        if isinstance(imports, list) and all(isinstance(x, str) for x in imports):
            return v[0], tuple(imports)
        return None

    def put(self, digest: str, dotted: str, fingerprint: str, imports: tuple[str, ...]) -> None:
        with self.lock:
            entries = self._load()
            old = entries.get(digest)
            by_module = old[1] if isinstance(old, list) and len(old) == 2 and isinstance(old[1], dict) else {}
            if dotted:
                by_module[dotted] = list(imports)
            entries[digest] = [fingerprint, by_module]
            self.added += 1

    def save(self) -> None:
        with self.lock:
            if not self.added or self.entries is None:
                return
            if len(self.entries) > self.LIMIT:
                self.entries = dict(list(self.entries.items())[-self.LIMIT // 2 :])
            tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")
            try:
                self.path.parent.mkdir(exist_ok=True)
                tmp.write_text(json.dumps(self.entries, separators=(",", ":")), encoding="utf-8")
                os.replace(tmp, self.path)
                self.added = 0
            except OSError:  # a read-only installation: the cache is only a cache
                try:
                    tmp.unlink(missing_ok=True)
                except OSError:
                    pass


#: the cache file; the environment variable SWEEP_FINGERPRINT_CACHE names another (tests use it)
_DEFAULT_CACHE = _ROOT / "__pycache__" / f"fingerprints.{sys.implementation.cache_tag}.json"
_DISK = _DiskCache(Path(os.environ.get("SWEEP_FINGERPRINT_CACHE") or _DEFAULT_CACHE))


@lru_cache(maxsize=1024)
def _source_facts(path: str, mtime_ns: int, size: int, dotted: str) -> tuple[str, tuple[str, ...]]:
    """(syntax-tree fingerprint, imported modules) of the file ``path`` as module ``dotted``
    ("" when only the fingerprint is asked for), from the disk cache when these bytes were
    seen before."""
    data = Path(path).read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    hit = _DISK.get(digest, dotted)
    if hit is not None:
        return hit
    tree = _parse(data.decode("utf-8"))
    imports = tuple(sorted(_imported(tree, dotted, Path(path).name == "__init__.py"))) if dotted else ()
    fingerprint = _tree_fingerprint(_strip_docstrings(tree))
    _DISK.put(digest, dotted, fingerprint, imports)
    return fingerprint, imports


def module_fingerprint(source: str) -> str:
    """sha256 of a module's syntax tree without docstrings.

    >>> module_fingerprint("x = 1  # one") == module_fingerprint("'Doc.'\\nx = 1\\n")
    True
    >>> module_fingerprint("x = 1") == module_fingerprint("x = 2")
    False
    """
    return _tree_fingerprint(_strip_docstrings(_parse(source)))


def _tree_fingerprint(tree: ast.AST) -> str:
    return hashlib.sha256(ast.dump(tree, annotate_fields=True, include_attributes=False).encode()).hexdigest()


def _module_file(root: Path, package: str, dotted: str) -> Path | None:
    """The file of module ``dotted`` inside ``package`` rooted at ``root``, or None."""
    if dotted != package and not dotted.startswith(package + "."):
        return None
    rel = Path(*dotted.split(".")[1:]) if "." in dotted else Path()
    for cand in (root / rel / "__init__.py", (root / rel).with_suffix(".py")):
        if rel != Path() or cand.name == "__init__.py":
            if cand.is_file():
                return cand
    return None


def _runtime_nodes(tree: ast.AST) -> Iterator[ast.AST]:
    """Every node of ``tree`` except those under ``if TYPE_CHECKING:`` (imports for the type
    checker only, never run)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                todo.extend(child.orelse)
            else:
                todo.append(child)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imported(tree: ast.AST, dotted: str, is_package: bool) -> set[str]:
    """Every module named by an import statement of module ``dotted`` (absolute names;
    ``from a import b`` names both ``a`` and ``a.b``, since ``b`` may be a submodule)."""
    here = dotted.split(".") if is_package else dotted.split(".")[:-1]
    names: set[str] = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names.add(mod)
            names.update(f"{mod}.{a.name}" for a in node.names)
    out: set[str] = set()
    for name in names:
        parts = name.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts) + 1))  # parent packages run too
    return out


#: CPython 3.11's parser keeps its recursion depth in interpreter state: two threads parsing at
#: once can fail with "SystemError: AST constructor recursion depth mismatch" (seen in a run
#: beside a Dask client's threads).  sweep parses its own files one at a time and once per
#: version of each file (the caches are keyed by path, mtime and size).
_PARSE_LOCK = threading.Lock()


def _parse(source: str) -> ast.AST:
    with _PARSE_LOCK:
        try:
            return ast.parse(source)
        except SystemError:  # another thread's parse (not sweep's) disturbed this one: once more
            return ast.parse(source)


def _file_imports(path: str, mtime_ns: int, size: int, dotted: str) -> tuple[str, ...]:
    return _source_facts(path, mtime_ns, size, dotted)[1]


def import_closure(entries: Iterable[str], root: Path = _ROOT, package: str = "sweep") -> list[Path]:
    """The files of the modules ``entries`` (dotted names) and of every module of ``package``
    they import, directly or not, sorted.

    >>> names = [p.name for p in import_closure(["sweep.fingerprint"])]
    >>> names == ["__init__.py", "fingerprint.py"]
    True
    """
    seen: dict[str, Path] = {}
    todo = list(entries)
    while todo:
        dotted = todo.pop()
        if dotted in seen:
            continue
        f = _module_file(root, package, dotted)
        if f is None:
            continue
        seen[dotted] = f
        st = f.stat()
        todo.extend(_file_imports(str(f), st.st_mtime_ns, st.st_size, dotted))
        parts = dotted.split(".")
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
    return sorted(set(seen.values()))


def code_fingerprint(entries: Iterable[str], root: Path = _ROOT, package: str = "sweep") -> str:
    """sha256 over the behaviour of the modules ``entries`` (dotted names such as
    ``"sweep.runner.worker"``) and of everything in ``package`` they import."""
    h = hashlib.sha256()
    for f in import_closure(entries, root, package):
        st = f.stat()
        h.update(str(f.relative_to(root)).encode())
        h.update(_file_fingerprint(str(f), st.st_mtime_ns, st.st_size).encode())
    _DISK.save()
    return h.hexdigest()
