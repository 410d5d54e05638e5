"""Stage fingerprints follow the import closure (sweep.fingerprint).

A tiny package is written to tmp_path and fingerprinted from its entry module: the
fingerprint changes when the entry starts to import another module of the package (and
again when that module changes), and not when a docstring, a comment or the formatting
changes.  Then the stages' own entries: the modules each stage runs are in its closure.
"""

import os
import textwrap
from pathlib import Path

from sweep.fingerprint import code_fingerprint, import_closure


def write(path: Path, text: str) -> None:
    """Write ``text`` and move the file's mtime on (the fingerprint caches per mtime and size)."""
    path.write_text(textwrap.dedent(text).lstrip())
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))


def tiny(tmp_path: Path) -> Path:
    root = tmp_path / "tiny"
    root.mkdir()
    write(root / "__init__.py", '"""A tiny package."""\n')
    write(
        root / "entry.py",
        '''
        """The entry module."""

        def solve(x):
            return 2 * x
        ''',
    )
    write(
        root / "helper.py",
        '''
        """A module nobody imports yet."""

        SCALE = 3.0
        ''',
    )
    return root


def fp(root: Path) -> str:
    return code_fingerprint(["tiny.entry"], root=root, package="tiny")


def test_an_added_import_changes_the_fingerprint(tmp_path):
    root = tiny(tmp_path)
    before = fp(root)
    assert [p.name for p in import_closure(["tiny.entry"], root=root, package="tiny")] == ["__init__.py", "entry.py"]
    # editing a module outside the closure changes nothing
    write(root / "helper.py", "SCALE = 4.0\n")
    assert fp(root) == before
    # the entry starts to import it, inside a function: the closure and the fingerprint grow
    write(
        root / "entry.py",
        '''
        """The entry module."""

        def solve(x):
            from tiny.helper import SCALE

            return 2 * x
        ''',
    )
    after = fp(root)
    assert after != before
    assert "helper.py" in [p.name for p in import_closure(["tiny.entry"], root=root, package="tiny")]
    # now an edit of the imported module counts
    write(root / "helper.py", "SCALE = 5.0\n")
    assert fp(root) != after


def test_docstrings_comments_and_formatting_do_not_count(tmp_path):
    root = tiny(tmp_path)
    before = fp(root)
    write(
        root / "entry.py",
        '''
        """The entry module, its docstring reworded."""


        def solve(x):  # a comment
            """Twice x."""
            return 2 * (x)
        ''',
    )
    assert fp(root) == before
    write(
        root / "entry.py",
        '''
        """The entry module."""

        def solve(x):
            return 3 * x
        ''',
    )
    assert fp(root) != before


def test_an_import_only_for_the_type_checker_does_not_count(tmp_path):
    root = tiny(tmp_path)
    before = fp(root)
    write(
        root / "entry.py",
        '''
        """The entry module."""
        from typing import TYPE_CHECKING

        if TYPE_CHECKING:
            from tiny import helper

        def solve(x):
            return 2 * x
        ''',
    )
    names = [p.name for p in import_closure(["tiny.entry"], root=root, package="tiny")]
    assert "helper.py" not in names and fp(root) != before  # the new statements count, the module does not


def test_the_stages_closures_hold_the_modules_they_run():
    from sweep.builder import BUILD_CODE
    from sweep.runner.tasks import RUN_CODE

    def rel(entries):
        root = Path(__import__("sweep").__file__).parent
        return {str(p.relative_to(root)) for p in import_closure(entries)}

    run = rel(RUN_CODE)
    # a worker's batch: the coupling, its modes and labels, the flutter fast path, the tables
    assert {"modes/coupling.py", "modes/modeshapes.py", "flutter/batch.py", "io/results.py"} <= run
    build = rel(BUILD_CODE)
    # the build's self-audit solves the direct reference (issue 21: the hand-kept list lacked these)
    assert {"modes/audit.py", "modes/direct.py", "modes/modal.py", "io/database.py"} <= build


def _fingerprint_in_a_fresh_process(root: Path, cache: Path) -> tuple[str, int]:
    """(fingerprint of tiny.entry, entries in the disk cache) computed by a new interpreter,
    which has only the disk cache to remember earlier processes by."""
    import json
    import subprocess
    import sys

    code = (
        "import sys; from pathlib import Path; from sweep.fingerprint import code_fingerprint; "
        f"print(code_fingerprint(['tiny.entry'], root=Path({str(root)!r}), package='tiny'))"
    )
    env = {**os.environ, "SWEEP_FINGERPRINT_CACHE": str(cache)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    entries = len(json.loads(cache.read_text())) if cache.exists() else 0
    return out.stdout.strip(), entries


def test_the_disk_cache_is_keyed_by_content_not_by_mtime_or_size(tmp_path):
    """A file edited to the same size and given back its old mtime still counts as changed in
    the next process: the cache on disk is keyed by the bytes' sha256.  (A key of mtime and
    size, as the in-process cache uses, would give the old fingerprint here.)  The cold and the
    warm process agree with this process's own computation from the sources."""
    root = tiny(tmp_path)
    cache = tmp_path / "cache.json"
    cold, n = _fingerprint_in_a_fresh_process(root, cache)
    assert n == 2  # the package and its entry (the helper module is not imported), from the first process
    warm, _ = _fingerprint_in_a_fresh_process(root, cache)
    assert cold == warm == fp(root)

    entry = root / "entry.py"
    st = entry.stat()
    text = entry.read_text()
    entry.write_text(text.replace("2 * x", "3 * x"))  # same size
    os.utime(entry, ns=(st.st_atime_ns, st.st_mtime_ns))  # same mtime
    assert entry.stat().st_size == st.st_size and entry.stat().st_mtime_ns == st.st_mtime_ns
    edited, n = _fingerprint_in_a_fresh_process(root, cache)
    assert edited != cold
    assert n == 3  # the edited file's new bytes are a new entry


def test_a_corrupt_or_unwritable_disk_cache_is_only_a_miss(tmp_path):
    """A cache file that is not JSON, or that holds entries of the wrong shape, gives the
    same fingerprint as no cache at all; a cache in a folder that cannot be created is
    never written, and the fingerprint is still computed."""
    root = tiny(tmp_path)
    reference, _ = _fingerprint_in_a_fresh_process(root, tmp_path / "first.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert _fingerprint_in_a_fresh_process(root, bad)[0] == reference
    import json

    poisoned = {k: ["0" * 64, {"tiny.entry": 5}] for k in json.loads((tmp_path / "first.json").read_text())}
    shaped = tmp_path / "shaped.json"
    shaped.write_text(json.dumps(poisoned))
    # a well-formed fingerprint with malformed imports is refused whole, not half used
    assert _fingerprint_in_a_fresh_process(root, shaped)[0] == reference
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    assert _fingerprint_in_a_fresh_process(root, blocked / "cache.json")[0] == reference
