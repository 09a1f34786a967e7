"""Output paths: checked before any work starts, written atomically.

The one policy for every file or folder hexcpg writes (``--plot``, ``--video``,
``--export``, ``--log``, ``--truth-log``, ``--out``):

* **Checked first.** :func:`check_output_file` and :func:`check_output_dir` refuse, with a
  :class:`~hexcpg.errors.ParameterError` naming the option, an unsupported suffix, a
  folder where a file is wanted (or a file where a folder is wanted), a path under a
  file, and a place that cannot be written (probed by creating and removing a temporary
  file in the nearest existing folder).
* **Missing parent folders are created**, like ``mkdir -p``, when the output is written
  (so a refused or failed run creates none).
* **Results are written atomically**: :func:`atomic_output` hands out a temporary file in
  the target's folder and renames it over the target only when writing succeeded, so a
  reader never sees half a file and a failure leaves the old file (or none). The
  per-tick ``--log`` CSV is the one exception: it is a stream, flushed every tick, so a
  crash keeps what ran.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import ParameterError

VIDEO_SUFFIXES = (".mp4", ".gif")
EXPORT_SUFFIXES = (".npz",)
CSV_SUFFIXES = (".csv",)
LOG_SUFFIXES = (".csv", ".mcap")  # --log: a telemetry CSV, or a ROS 2 bag
# The suffixes of each kind of output, by its option's name; a figure's: figure_suffixes(); any other a CSV.
OUTPUT_SUFFIXES = {
    "video": VIDEO_SUFFIXES,
    "export": EXPORT_SUFFIXES,
    "urdf": (".urdf",),
    "log": LOG_SUFFIXES,
    "ros2_control_yaml": (".yaml", ".yml"),
}
# The option of every output file, by its name in a command's options (argparse's dest); its
# suffixes: output_suffixes (``to``: a log, converted).
OUTPUT_OPTIONS = {
    "plot": "--plot",
    "video": "--video",
    "export": "--export",
    "log": "--log",
    "truth_log": "--truth-log",
    "urdf": "--urdf",
    "to": "--to",
    "ros2_control_yaml": "--ros2-control-yaml",
}


def figure_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib can write (``.png``, ``.pdf``, ``.svg`` ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(f".{ext}" for ext in FigureCanvasBase.get_supported_filetypes()))


def output_suffixes(kind: str) -> tuple[str, ...]:
    """The suffixes an output of ``kind`` (:data:`OUTPUT_SUFFIXES`, or ``plot``) accepts: matplotlib's
    formats are asked for only when a figure is to be written; a kind not listed is a CSV."""
    if kind == "plot":
        return figure_suffixes()
    return OUTPUT_SUFFIXES.get(kind, CSV_SUFFIXES)


def _nearest_existing(p: Path) -> Path:
    q = p
    while not q.exists() and q != q.parent:
        q = q.parent
    return q


def _check_folder_writable(folder: Path, option: str, path: str) -> None:
    """The nearest existing ancestor of ``folder`` must be a folder we can create files in."""
    base = _nearest_existing(folder.absolute())
    if not base.is_dir():
        raise ParameterError(option, path, f"a path under a folder, but {base} is a file")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError as exc:
        raise ParameterError(option, path, f"a path in a writable place, but {base} is not ({exc.strerror})") from None


def check_output_file(path: str | os.PathLike[str], option: str, suffixes: tuple[str, ...]) -> Path:
    """``path`` as a file hexcpg may write, or :class:`ParameterError` naming ``option``."""
    p = Path(path)
    text = str(path)
    if p.suffix.lower() not in suffixes:
        listed = ", ".join(suffixes[:-1]) + " or " + suffixes[-1] if len(suffixes) > 1 else suffixes[0]
        raise ParameterError(option, text, f"a file ending in {listed}")
    if p.is_dir():
        raise ParameterError(option, text, "a file, but it is a folder")
    if p.exists() and not p.is_file():
        raise ParameterError(option, text, "a regular file")
    _check_folder_writable(p.parent, option, text)
    if p.exists() and not os.access(p, os.W_OK):
        raise ParameterError(option, text, "a writable file, but it is read-only")
    return p


def check_output_dir(path: str | os.PathLike[str], option: str) -> list[str]:
    """``path`` as a folder hexcpg may write into; returns the names already in it."""
    p = Path(path)
    text = str(path)
    if p.exists() and not p.is_dir():
        raise ParameterError(option, text, "a folder, but it is a file")
    _check_folder_writable(p, option, text)
    return sorted(q.name for q in p.iterdir()) if p.is_dir() else []


def output_files(options: Mapping[str, object]) -> list[tuple[str, str]]:
    """(kind, path) of every output file in a command's ``options`` (:data:`OUTPUT_OPTIONS`'s
    names; a list of paths where an option may come twice, as ``--log``)."""
    out = []
    for kind in OUTPUT_OPTIONS:
        value = options.get(kind)
        out += [(kind, str(path)) for path in (value if isinstance(value, list) else [value] if value else [])]
    return out


def check_log_paths(paths: Sequence[str]) -> None:
    """``--log`` given once or twice: at most one file of each suffix, each named once."""
    suffixes = [Path(p).suffix for p in paths]
    if len(set(suffixes)) != len(suffixes):
        raise ParameterError("--log", list(paths), "one FILE.csv, one FILE.mcap, or one of each")


def check_outputs(
    options: Mapping[str, object], folders: Sequence[tuple[str, str]] = (), resume: bool = False
) -> list[tuple[str, list[str]]]:
    """Every output path of a command's ``options``, checked before any work starts: each file
    (:func:`output_files`) by its kind's suffixes, ``--log``'s pair, and the ``folders``
    ((name, option) pairs: demo, reproduce and optimize ``--out``, export ``--mjcf``) as folders.
    Returns each non-empty folder with the names a rerun replaces (none where ``resume``:
    optimize's ``--resume`` goes on there)."""
    for kind, path in output_files(options):
        check_output_file(path, OUTPUT_OPTIONS[kind], output_suffixes("log" if kind == "to" else kind))
    if isinstance(options.get("log"), list):
        check_log_paths(options["log"])  # type: ignore[arg-type]
    replaced = []
    for name, option in folders:
        folder = options.get(name)
        if folder and not resume:
            names = check_output_dir(str(folder), option)
            if names:
                replaced.append((str(folder), names))
    return replaced


def written_files(options: Mapping[str, object]) -> dict[str, int]:
    """The output files of a command's ``options`` (:func:`output_files`) that exist now: path -> bytes."""
    return {path: Path(path).stat().st_size for _, path in output_files(options) if Path(path).is_file()}


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that replaces ``path`` on success.

    Missing parent folders are created. On any exception the temporary file is removed
    and ``path`` is left as it was.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    # the writer creates it (default permissions); the suffix stays last for format detection
    tmp = p.with_name(f".{p.stem}.{os.getpid()}.tmp{p.suffix}")
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through :func:`atomic_output`; returns the path."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN and inf as None and numpy scalars as Python ones (strict JSON)."""
    import numpy as np

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return json_safe(obj.item())
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
