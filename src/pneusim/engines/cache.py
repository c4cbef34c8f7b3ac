"""Where the compiled engine is cached, and how a missing, stale or damaged cache is handled.

numba caches a compiled function beside a stamp of *its own* source file only, not of the
modules whose functions it compiled in; and when the folder it is told to use cannot be
written, it silently falls back to a ``__pycache__`` beside the source, where an edited
model would load stale machine code. Here:

- the cache folder is keyed on a hash of every source file of the package that holds
  compiled code (:func:`source_digest`), so an edited or upgraded model compiles afresh
  while edits elsewhere keep the cache; ``PNEUSIM_CACHE_DIR`` sets its parent (default: the
  user's cache folder);
- a folder that cannot be written is replaced by one under the system's temporary folder
  (a complete read-only cache is copied there first, so it loads rather than recompiles);
  when no folder can be written, caching is off and every process compiles, never stale;
- every compiled function is checked to cache under the chosen folder and nowhere else;
- :func:`will_compile` tells, before the first call, whether a compile is about to happen
  (so the one-line notice of :func:`ready` is shown exactly when it does);
- :func:`recovering` runs the first call and, when numba fails while *loading* the cache (a
  truncated or corrupted file), says so in one line, removes the damaged files and runs
  again, which compiles and rewrites them.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
import tempfile
import traceback
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from numba import config as numba_config
from numba import njit

T = TypeVar("T")

PACKAGE = Path(__file__).resolve().parent.parent
"""The package's folder: every compiled source lies under it."""
MARKERS = (b"@jitable", b"@compiled", b"@njit")
"""A source file holding one of these decorators feeds the compiled engine."""


def source_digest(root: Path = PACKAGE) -> str:
    """Hash of every source file under ``root`` that holds compiled code (16 hex digits)."""
    digest = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        text = f.read_bytes()
        if any(m in text for m in MARKERS) or f.name == "_jit.py":
            digest.update(f.relative_to(root).as_posix().encode())
            digest.update(text)
    return digest.hexdigest()[:16]


def preferred_dir() -> Path:
    """The cache folder asked for: ``$PNEUSIM_CACHE_DIR`` (or the user cache)/engine-DIGEST."""
    base = os.environ.get("PNEUSIM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "pneusim")
    return Path(base) / f"engine-{source_digest()}"


def _writable(path: Path) -> bool:
    """Whether ``path`` exists or can be made, and a file can be written in it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _copy_into(src: Path, dst: Path) -> None:
    """Copy the cache files of ``src`` into ``dst`` (each atomically; existing ones kept)."""
    for f in src.rglob("*"):
        if not f.is_file() or f.suffix not in (".nbi", ".nbc"):
            continue
        target = dst / f.relative_to(src)
        if target.exists():
            continue
        with contextlib.suppress(OSError):
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f"{target.name}.{uuid.uuid4().hex[:12]}.tmp")
            shutil.copyfile(f, tmp)
            os.replace(tmp, target)


def choose_dir() -> tuple[Path | None, str | None]:
    """The folder to cache in (None: caching off) and a note for the user (None: none)."""
    want = preferred_dir()
    if _writable(want):
        return want, None
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    alt = Path(tempfile.gettempdir()) / f"pneusim-{uid}-cache" / want.name
    if _writable(alt):
        if want.is_dir():
            _copy_into(want, alt)
        return alt, f"the engine cache folder {want} cannot be written; using {alt}"
    return None, (f"no folder for the engine cache can be written ({want}, {alt}); every "
                  "run compiles the engine (set PNEUSIM_CACHE_DIR to a writable folder)")


CACHE_DIR, NOTE = choose_dir()
DISPATCHERS: list[Any] = []
"""Every compiled function of the engine, in the order they were declared."""
ENTRY_POINTS: list[Any] = []
"""The compiled functions called from Python (the others are compiled into them); each is
passed to :func:`ready` before it is called."""


def compiled(*, entry: bool = False, borrows: bool = False,
             **options: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` with caching under :data:`CACHE_DIR` only (or none at all).

    ``entry``: the function is called from Python (see :func:`will_compile`); the others
    are called only from compiled code, so numba makes them no wrappers for Python callers
    or for first-class use (``no_cpython_wrapper``, ``no_cfunc_wrapper``): a wrapper unboxes
    every argument, and made a quarter of the first compile when the model's constants were
    a named tuple unboxed field by field (they are a record now,
    :func:`pneusim.model.constants.as_record`). ``borrows``: the function only reads and
    writes the arrays it is given (it makes, keeps and returns none), so it is compiled
    without reference counting, as the model's functions are
    (:func:`pneusim.model._jit.jitable`).
    """
    if borrows:
        options["_nrt"] = False
    if not entry:
        options.update(no_cpython_wrapper=True, no_cfunc_wrapper=True)

    def wrap(f: Callable[..., Any]) -> Any:
        saved = numba_config.CACHE_DIR
        numba_config.CACHE_DIR = str(CACHE_DIR) if CACHE_DIR is not None else saved
        try:
            dispatcher = njit(cache=CACHE_DIR is not None, **options)(f)
        finally:
            numba_config.CACHE_DIR = saved
        if CACHE_DIR is not None and not _caches_under(dispatcher, CACHE_DIR):
            _disable(dispatcher)  # numba fell back to another folder: stale code could load
        DISPATCHERS.append(dispatcher)
        if entry:
            ENTRY_POINTS.append(dispatcher)
        return dispatcher

    return wrap


def _cache_path(dispatcher: Any) -> Path | None:
    """The folder numba caches ``dispatcher`` in (None when it does not cache it)."""
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    return None if path is None else Path(path)


def _caches_under(dispatcher: Any, root: Path) -> bool:
    path = _cache_path(dispatcher)
    return path is not None and Path(os.path.abspath(path)).is_relative_to(
        os.path.abspath(root))


def _disable(dispatcher: Any) -> None:
    from numba.core.caching import NullCache

    dispatcher._cache = NullCache()


def will_compile(dispatcher: Any) -> bool:
    """Whether the next call of ``dispatcher`` will compile rather than load from the cache.

    True unless it is compiled already in this process or the cache's index holds an entry
    for its present source (numba's own freshness stamp).
    """
    if getattr(dispatcher, "signatures", None):
        return False
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None:
        return True
    try:
        return not cache_file._load_index()
    except Exception:  # a damaged index: the load fails and is rebuilt (recovering)
        return True


def _while_loading_cache(exc: BaseException) -> bool:
    """Whether ``exc`` was raised inside numba's cache loading (a damaged cache file)."""
    here = os.path.join("numba", "core", "caching.py")
    return any(frame.filename.endswith(here)
               for frame in traceback.extract_tb(exc.__traceback__))


def clear() -> list[Path]:
    """Remove the cache files of the compiled functions not yet loaded in this process.

    Those loaded already read their files whole; the others (the damaged one among them)
    are compiled afresh and rewritten. Returns the folders touched.
    """
    folders: set[Path] = set()
    for d in DISPATCHERS:
        folder = _cache_path(d)
        if folder is None or d.signatures:
            continue
        stem = f"{Path(d.py_func.__code__.co_filename).stem}.{d.py_func.__qualname__}-"
        for f in folder.glob(f"{stem}*"):
            if f.suffix in (".nbi", ".nbc"):
                with contextlib.suppress(OSError):
                    f.unlink()
                    folders.add(folder)
    return sorted(folders)


def _index_damaged(dispatcher: Any) -> bool:
    """Whether the cache index of ``dispatcher`` exists but cannot be read."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None or dispatcher.signatures:
        return False
    try:
        cache_file._load_index()
    except Exception:
        return True
    return False


def _report_damage(what: str) -> None:
    """Clear the damaged cache and say so, in one line."""
    folders = clear()
    where = ", ".join(str(f) for f in folders) or str(CACHE_DIR)
    print(f"pneusim: the compiled engine's cache is damaged ({' '.join(what.split())[:100]});"
          f" removed it from {where} and compiling afresh ...", file=sys.stderr, flush=True)


def recovering(run: Callable[[], T], restart: Callable[[], None]) -> T:
    """``run()``; if it fails while loading a damaged cache, clear it, ``restart()``, rerun."""
    try:
        return run()
    except Exception as exc:
        if not _while_loading_cache(exc):
            raise
        _report_damage(f"{type(exc).__name__}: {exc}")
        restart()
        return run()


_NOTED = False
_COMPILE_SAID: set[str] = set()
_READY: set[int] = set()
ENGINE = "the simulation engine"
NOTICES: dict[int, str] = {}
"""What the compile notice of an entry point names, by the dispatcher's ``id``, where it is
not the simulation engine itself (a part of it compiled on its first use)."""


_ENTRIES: dict[int, tuple[int, Any]] = {}


def entry_point(dispatcher: Any) -> Any:
    """The compiled function a dispatcher with one signature calls, or the dispatcher.

    A call of a dispatcher first works out the types of its arguments to choose what to
    call, which for the engine's entry points (with some twenty arrays and tuples of
    arrays) costs more than the call itself. A run whose arguments keep their
    types calls the dispatcher once, to have it checked and compiled or loaded, and the
    function it chose from then on. Kept per dispatcher and its count of signatures (a
    dispatcher's own list of them hashes every type, 0.1 ms). A plain function (numba
    absent or disabled) is itself.
    """
    overloads = getattr(dispatcher, "overloads", None)
    if overloads is None:
        return dispatcher
    n = len(overloads)
    kept = _ENTRIES.get(id(dispatcher))
    if kept is None or kept[0] != n:
        only = next(iter(overloads.values())).entry_point if n == 1 else dispatcher
        kept = _ENTRIES[id(dispatcher)] = (n, only)
    return kept[1]


def ready(dispatcher: Any) -> bool:
    """Before a call of an entry point: say on stderr, once, that it compiles, if it will.

    Returns whether this call will compile (the caller may leave that time out of a
    budget). The first call in a process also passes on the note of :func:`choose_dir` (a
    cache folder that could not be written), and clears a cache whose index is damaged. A
    function already compiled or loaded in this process costs one set lookup.
    """
    global _NOTED
    if id(dispatcher) in _READY:
        return False
    _READY.add(id(dispatcher))
    if not _NOTED:
        _NOTED = True
        if NOTE is not None:
            print(f"pneusim: {NOTE}", file=sys.stderr, flush=True)
    what = NOTICES.get(id(dispatcher), ENGINE)
    if _index_damaged(dispatcher):
        _report_damage(dispatcher.py_func.__qualname__ + "'s index cannot be read")
        _COMPILE_SAID.add(what)
        return True
    compiles = will_compile(dispatcher)
    # once for each part; the engine's own notice covers the small entry points compiled
    # after any part (set_commands)
    if compiles and what not in _COMPILE_SAID and not (what == ENGINE and _COMPILE_SAID):
        _COMPILE_SAID.add(what)
        print(f"pneusim: compiling {what} (once; later runs load it from the cache) ...",
              file=sys.stderr, flush=True)
    return compiles
