"""Outputs: the files of a run or a comparison, written atomically.

Each file goes to a temporary name in its target folder and is renamed into place only once
every file is complete (:func:`write_files`), so an interrupted or failed write leaves no
half-written file under a final name.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import Result
from .errors import InputError
from .model.layout import COLUMNS


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars and arrays made plain Python, non-finite floats None."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)


def write_csv(result: Result, path: str | os.PathLike[str]) -> None:
    """Write the time series of ``result``, columns and header as in :data:`COLUMNS`."""
    result.timeseries.to_csv(path, columns=list(COLUMNS), index=False, float_format="%.10g")


def write_json(summary: Mapping[str, Any], path: str | os.PathLike[str]) -> None:
    """Write a summary dict as JSON (None and non-finite numbers as null)."""
    text = json.dumps(jsonable(summary), indent=2, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")


def check_output_dir(out_dir: str | os.PathLike[str]) -> None:
    """Refuse (:class:`InputError`) an output path that cannot become a folder of results.

    Refused: a path whose first existing part is not a folder, a symbolic link that leads
    nowhere, a name longer than the file system allows.
    """
    path = Path(out_dir)
    for p in (path, *path.parents):
        try:
            if p.is_symlink() and not p.exists():
                raise InputError(f"--out {out_dir}: {p} is a symbolic link to nothing "
                                 f"({os.readlink(p)}); remove it or give another folder")
            if p.exists():
                if not p.is_dir():
                    raise InputError(f"--out {out_dir}: {p} exists and is not a directory")
                break
        except OSError as exc:
            what = exc.strerror or str(exc)
            raise InputError(f"--out {_short(os.fspath(out_dir))}: {what.lower()}") from None


def _short(text: str) -> str:
    return text if len(text) <= 80 else text[:60] + "..." + text[-12:]


def _make_dirs(path: Path, made: list[Path]) -> None:
    """Create ``path`` and missing parents, recording each one created in ``made``."""
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        d.mkdir()
        made.append(d)


def write_files(
    out_dir: str | os.PathLike[str], writers: Mapping[str, Callable[[Path], None]]
) -> list[Path]:
    """Write files into ``out_dir`` atomically; return the paths written.

    ``writers`` maps a path relative to ``out_dir`` to a function that writes that file to
    the path it is given.

    Every file is first written under a temporary name beside its target; only when all are
    complete are they renamed into place (``os.replace``). On any exception, or an
    interrupt, the temporaries and any directories made here are removed, so that no
    half-written file remains, and the exception goes on.
    """
    out = Path(out_dir)
    made: list[Path] = []
    temps: list[tuple[Path, Path]] = []
    try:
        for rel, write in writers.items():
            target = out / rel
            _make_dirs(target.parent, made)
            tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
            temps.append((tmp, target))
            write(tmp)
        for tmp, target in temps:
            os.replace(tmp, target)
    except BaseException:
        for tmp, _ in temps:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
        for d in reversed(made):
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
    return [target for _, target in temps]


def write_outputs(
    results: Result | tuple[Result, Result, Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    *,
    plots: bool = True,
) -> list[Path]:
    """Write the files of a run or of a comparison into ``out_dir``, atomically.

    A :class:`~pneusim.analysis.Result` gives ``timeseries.csv``, ``summary.json`` and
    ``run.png``. The ``(plain, bridging, summary)`` triple of
    :func:`pneusim.analysis.compare` gives ``summary.json`` (the comparison),
    ``plain/`` and ``bridging/`` each with ``timeseries.csv`` and ``summary.json``, and
    ``compare.png``. Returns the paths written.
    """
    from . import plots as plotting

    writers: dict[str, Callable[[Path], None]] = {}
    if isinstance(results, Result):
        run = results
        writers["timeseries.csv"] = lambda p: write_csv(run, p)
        writers["summary.json"] = lambda p: write_json(run.summary, p)
        if plots:
            writers["run.png"] = lambda p: plotting.plot_run(run, p)
    else:
        plain, bridging, summary = results
        writers["summary.json"] = lambda p: write_json(summary, p)
        for label, res in (("plain", plain), ("bridging", bridging)):
            writers[f"{label}/timeseries.csv"] = lambda p, r=res: write_csv(r, p)
            writers[f"{label}/summary.json"] = lambda p, r=res: write_json(r.summary, p)
        if plots:
            writers["compare.png"] = lambda p: plotting.plot_compare(plain, bridging, p)
    return write_files(out_dir, writers)
