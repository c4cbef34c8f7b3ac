"""The compiled engine's cache: never stale, never silent, never stuck on a damaged file.

The fast tests compile a one-line function of their own through the same machinery
(:mod:`pneusim.engines.cache`) in fresh processes; the slow ones compile the whole engine in two
installations of the package in temporary folders.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pneusim
from pneusim.engines import cache as _cache

PACKAGE = Path(pneusim.__file__).resolve().parent
SRC = PACKAGE.parent
NOTICE = "pneusim: compiling the simulation engine"

TOY = """
from pneusim.engines.cache import compiled

@compiled(entry=True)
def bump(x):
    return x + 1.0
"""

PROBE = """
import sys
from pneusim.engines import cache as _cache
import toy
print("will_compile", _cache.will_compile(toy.bump))
print("path", _cache._cache_path(toy.bump))
print("value", _cache.recovering(lambda: toy.bump(1.0), lambda: None))
"""


def _env(tmp: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp / "mod"), str(SRC)])
    env["TMPDIR"] = str(tmp / "tmp")
    (tmp / "tmp").mkdir(exist_ok=True)
    env.update(extra)
    return env


def _probe(tmp: Path, **extra: str) -> tuple[dict[str, str], str]:
    (tmp / "mod").mkdir(exist_ok=True)
    (tmp / "mod" / "toy.py").write_text(TOY)
    proc = subprocess.run([sys.executable, "-c", PROBE], env=_env(tmp, **extra),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    return out, proc.stderr


def test_a_function_compiles_once_then_loads_from_the_cache_folder(tmp_path):
    cache = tmp_path / "cache"
    first, _ = _probe(tmp_path, PNEUSIM_CACHE_DIR=str(cache))
    assert first["will_compile"] == "True" and first["value"] == "2.0"
    assert Path(first["path"]).is_relative_to(cache)
    assert list(Path(first["path"]).glob("toy.bump-*.nbi"))
    second, _ = _probe(tmp_path, PNEUSIM_CACHE_DIR=str(cache))
    assert second["will_compile"] == "False"
    assert not (tmp_path / "mod" / "__pycache__").exists() or \
        not list((tmp_path / "mod" / "__pycache__").glob("*.nbi"))


def test_an_unwritable_cache_folder_is_replaced_never_left_to_numbas_fallback(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    out, _ = _probe(tmp_path, PNEUSIM_CACHE_DIR=str(blocker / "cache"))
    where = Path(out["path"])
    assert where.is_relative_to(tmp_path / "tmp")  # under the temporary folder
    # numba's own fallback, a __pycache__ keyed on the source file alone, is never used
    assert not (tmp_path / "mod" / "__pycache__").exists()


def test_with_no_writable_folder_caching_is_off_and_every_process_compiles(monkeypatch,
                                                                          tmp_path):
    monkeypatch.setattr(_cache, "_writable", lambda p: False)
    folder, note = _cache.choose_dir()
    assert folder is None and "every run compiles" in note and "PNEUSIM_CACHE_DIR" in note
    # what the engine then does: no cache file anywhere, a compile in every process
    off = PROBE.replace("from pneusim.engines import cache as _cache\n",
                        "from pneusim.engines import cache as _cache\n_cache.CACHE_DIR = None\n")
    (tmp_path / "mod").mkdir()
    (tmp_path / "mod" / "toy.py").write_text(TOY)
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", off], env=_env(tmp_path),
                              capture_output=True, text=True, timeout=120)
        out = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
        assert out == {"will_compile": "True", "path": "None", "value": "2.0"}, proc.stderr
    assert not (tmp_path / "mod" / "__pycache__").exists()


def test_the_note_names_the_folder_that_cannot_be_written(monkeypatch, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    monkeypatch.setenv("PNEUSIM_CACHE_DIR", str(blocker / "c"))
    monkeypatch.setattr(_cache.tempfile, "gettempdir", lambda: str(tmp_path / "t"))
    folder, note = _cache.choose_dir()
    assert folder is not None and folder.is_relative_to(tmp_path / "t")
    assert note.startswith(f"the engine cache folder {blocker / 'c'}") and str(folder) in note


def test_a_complete_read_only_cache_is_copied_to_the_fallback_to_load_from(monkeypatch,
                                                                          tmp_path):
    ro = tmp_path / "ro"
    monkeypatch.setenv("PNEUSIM_CACHE_DIR", str(ro))
    want = _cache.preferred_dir()
    (want / "pkg_abc").mkdir(parents=True)
    (want / "pkg_abc" / "engine.f-1.py311.nbi").write_bytes(b"index")
    (want / "pkg_abc" / "engine.f-1.py311.1.nbc").write_bytes(b"code")
    (want / "pkg_abc" / "notes.txt").write_text("not a cache file")
    real = _cache._writable
    monkeypatch.setattr(_cache, "_writable", lambda p: p != want and real(p))
    monkeypatch.setattr(_cache.tempfile, "gettempdir", lambda: str(tmp_path / "t"))
    folder, _ = _cache.choose_dir()
    assert (folder / "pkg_abc" / "engine.f-1.py311.nbi").read_bytes() == b"index"
    assert (folder / "pkg_abc" / "engine.f-1.py311.1.nbc").read_bytes() == b"code"
    assert not (folder / "pkg_abc" / "notes.txt").exists()


@pytest.mark.parametrize("damage", ["truncate-code", "garbage-index"])
def test_a_damaged_cache_file_is_reported_in_one_line_and_rebuilt(tmp_path, damage):
    cache = tmp_path / "cache"
    first, _ = _probe(tmp_path, PNEUSIM_CACHE_DIR=str(cache))
    folder = Path(first["path"])
    if damage == "truncate-code":
        f = next(folder.glob("toy.bump-*.nbc"))
        f.write_bytes(f.read_bytes()[:100])
    else:
        next(folder.glob("toy.bump-*.nbi")).write_bytes(b"garbage")
    out, err = _probe(tmp_path, PNEUSIM_CACHE_DIR=str(cache))
    assert out["value"] == "2.0"
    if damage == "truncate-code":  # found while loading: one line, then rebuilt
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "cache is damaged" in lines[0] and str(folder) in lines[0]
    again, err = _probe(tmp_path, PNEUSIM_CACHE_DIR=str(cache))
    assert again["will_compile"] == "False" and again["value"] == "2.0" and not err


def test_the_cache_key_follows_the_compiled_sources_only(tmp_path):
    copy = tmp_path / "pneusim"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = _cache.source_digest(copy)
    assert before == _cache.source_digest(PACKAGE)
    (copy / "cli.py").write_text((copy / "cli.py").read_text() + "\n# an edit\n")
    assert _cache.source_digest(copy) == before  # no compiled code there
    model = next(p for p in copy.rglob("*.py") if "def pressure_force" in p.read_text())
    model.write_text(model.read_text() + "\n# an edit\n")
    assert _cache.source_digest(copy) != before


# --- the whole engine, two installations ---------------------------------------------

def _install(root: Path) -> Path:
    shutil.copytree(PACKAGE, root / "pneusim", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _run(install: Path, out: Path, SCIPY: str = "", **env: str) -> tuple[dict, str]:
    e = dict(os.environ, PYTHONPATH=str(install), **env)
    engine = ["--set", "solver.engine=scipy"] if SCIPY else []
    proc = subprocess.run([sys.executable, "-m", "pneusim", "run", "--out", str(out),
                           "--set", "solver.rtol=1e-4", *engine], env=e, capture_output=True,
                          text=True, timeout=600, cwd=install)
    assert proc.returncode == 0, proc.stderr
    return json.loads((out / "summary.json").read_text()), proc.stderr


BATCH = ("from pneusim.batch import run_batch; "
         "t = run_batch([{}, {'load.M_L': 3.0}]).summary; "
         "assert (t.status == 'ok').all(), t.status; "
         "print(repr(list(t.supply_air_kg)))")
"""Two variants of the reference task in a batch (no time series kept)."""


def _batch_process(install: Path, **env: str) -> subprocess.Popen:
    e = dict(os.environ, PYTHONPATH=str(install), **env)
    return subprocess.Popen([sys.executable, "-c", BATCH], env=e, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=install)


def _batch(install: Path, **env: str) -> str:
    """The batch in a process of its own; its stderr."""
    out, err = _batch_process(install, **env).communicate(timeout=600)
    assert out, err
    return err


@pytest.mark.slow
def test_two_installations_announce_each_compile_and_never_run_stale_code(tmp_path):
    # A caches in a writable folder; B, elsewhere, is told to use one it cannot write.
    cache = {"PNEUSIM_CACHE_DIR": str(tmp_path / "cache")}
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    unwritable = {"PNEUSIM_CACHE_DIR": str(blocker / "cache"), "TMPDIR": str(tmp_path)}
    a, b = _install(tmp_path / "a"), _install(tmp_path / "b")
    # Four processes at once on the empty cache, one of them killed while it compiles: the
    # three others finish with the same figures, and the next process loads what they
    # left, silently. The recorder and the outputs' evaluation are part of the one entry
    # point a batch compiles too, so a run that keeps a time series then loads everything,
    # silently.
    procs = [_batch_process(a, **cache) for _ in range(4)]
    time.sleep(5.0)
    procs[0].send_signal(signal.SIGKILL)
    results = [p.communicate(timeout=900) for p in procs]
    assert procs[0].returncode == -signal.SIGKILL
    figures = {out for out, _ in results[1:]}
    assert len(figures) == 1 and all(NOTICE in err for _, err in results[1:])
    assert _batch(a, **cache) == ""
    sa, err = _run(a, tmp_path / "oa", **cache)
    assert err == ""  # loaded, and nothing said
    # B is killed while it compiles; the next run compiles again, and says so.
    killed = subprocess.Popen([sys.executable, "-m", "pneusim", "run", "--out",
                               str(tmp_path / "killed")], cwd=b,
                              env=dict(os.environ, PYTHONPATH=str(b), **unwritable),
                              stderr=subprocess.PIPE, stdout=subprocess.PIPE)
    time.sleep(3.0)
    killed.kill()
    killed.communicate(timeout=60)
    assert not (tmp_path / "killed").exists()
    sb, err = _run(b, tmp_path / "ob", **unwritable)
    assert "cannot be written" in err and NOTICE in err  # another path: a compile of its own
    _, err = _run(b, tmp_path / "ob2", **unwritable)
    assert NOTICE not in err  # loaded from the folder that replaced the unwritable one
    assert sa == sb
    # An edit of B's model must reach B's results: compiled afresh, equal to B's scipy run.
    model = next(p for p in (b / "pneusim").rglob("*.py")
                 if "return P1 * A1 - P2 * A2 - Pa * Ar" in p.read_text())
    model.write_text(model.read_text().replace("return P1 * A1 - P2 * A2 - Pa * Ar",
                                               "return 0.8 * (P1 * A1 - P2 * A2 - Pa * Ar)"))
    edited, err = _run(b, tmp_path / "ob3", **unwritable)
    assert NOTICE in err
    reference, _ = _run(b, tmp_path / "ob4", **unwritable, SCIPY="1")
    assert edited["extension_time_s"] == pytest.approx(reference["extension_time_s"],
                                                       rel=2e-3)
    assert edited["extension_time_s"] > 1.03 * sa["extension_time_s"]


@pytest.mark.slow
def test_the_ndf_is_compiled_on_its_first_run_and_announced(tmp_path):
    # The default entry point leaves the NDF's code out (compiled.ENTRY_POINTS): its
    # functions are not even compiled there. A first run of the NDF compiles its twin of
    # the loop, and says so; the next run loads it, silently.
    run = ("import pneusim; from pneusim.engines import ndf; pneusim.simulate("
           "pneusim.System().with_overrides({'tube.L_t': 0.0}), pneusim.reference_task(False), "
           "pneusim.SolverOptions(scheme='%s')); print(len(ndf.predict.signatures))")
    env = dict(os.environ, PNEUSIM_CACHE_DIR=str(tmp_path / "cache"))
    done = [subprocess.run([sys.executable, "-c", run % scheme], env=env, capture_output=True,
                           text=True, timeout=900) for scheme in ("trbdf2", "bdf", "bdf")]
    assert all(p.returncode == 0 for p in done), [p.stderr for p in done]
    # what each compiling process compiled (the third loads the twin: nothing compiled)
    assert [p.stdout.strip() for p in done[:2]] == ["0", "1"]
    assert done[0].stderr == NOTICE + " (once; later runs load it from the cache) ...\n"
    assert done[1].stderr == ("pneusim: compiling the simulation engine with its NDF "
                              "integrator (solver.scheme = bdf) (once; later runs load it "
                              "from the cache) ...\n")
    assert done[2].stderr == ""
