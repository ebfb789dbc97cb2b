"""Where a command may write, checked before any work, and which old outputs it may remove.

Rules, each refused with one line naming the option and the path:

- never a device, FIFO or socket (an atomic rename would replace ``/dev/null``);
- never an input of the same run (the design, its SVG files, the structure being read);
- a folder of outputs only when everything in it is an output of that command, so that a
  user's own files are never replaced or mixed in; never the filesystem's root;
- without ``--out``, the default folder ``output/<name>`` must lie inside ``output/``.

Old outputs are removed only when the folder's manifest (:data:`MANIFEST`, written by each
run) says this program wrote them, never by a name pattern.
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

from ..errors import Code, Problem, ScissorfabError

__all__ = ["OutputPathError", "MANIFEST", "BUILD_OUTPUTS", "SWEEP_OUTPUTS", "special_kind",
           "check_output_file", "check_output_folder", "check_default_folder",
           "read_manifest", "write_manifest"]

MANIFEST = ".scissorfab-outputs.json"
#: Names ``build`` and ``fabricate`` write (plates are numbered).
BUILD_OUTPUTS = re.compile(
    r"(structure|report|clearance)\.json|plate(-[0-9]+)?\.(3mf|stl)|assembly\.(stl|step)"
    r"|cutlist\.(dxf|csv|md)|bom\.(csv|md)|deployment\.(svg|gif)|deflection\.svg"
    r"|viewer\.html|assembly\.pdf")
#: Names ``sweep`` writes.
SWEEP_OUTPUTS = re.compile(r"sweep\.csv|pareto\.svg|best-[0-9]+\.toml")


class OutputPathError(ScissorfabError, ValueError):
    """An output path that must not be written."""


def special_kind(path) -> str | None:
    """``"device"``, ``"FIFO"`` or ``"socket"`` when ``path`` (followed) is one, else None."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    if stat.S_ISFIFO(mode):
        return "FIFO"
    if stat.S_ISSOCK(mode):
        return "socket"
    return None


def _same(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _inputs(inputs) -> list:
    return [Path(p) for p in inputs if p is not None]


def check_output_file(path, *, flag: str, inputs=()) -> Path:
    """Refuse to write the file ``path`` when it is special, a folder or an input."""
    path = Path(path)
    kind = special_kind(path)
    if kind:
        raise OutputPathError(Problem(
            f"{flag} {path}", f"is a {kind}, not a file: name a file to write", Code.FILE))
    if path.is_dir():
        raise OutputPathError(Problem(
            f"{flag} {path}", "is a folder: name the file to write", Code.FILE))
    for source in _inputs(inputs):
        if _same(path, source) or path.resolve() == source.resolve():
            raise OutputPathError(Problem(
                f"{flag} {path}", "is an input of this run: name another "
                                  "file, so that it is not overwritten", Code.FILE))
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise OutputPathError(Problem(f"{flag} {path}", f"{parent} is not a folder", Code.FILE))
    return path


def read_manifest(folder) -> list:
    """Names this program wrote into ``folder`` last time (empty when it wrote none)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError):
        return []
    names = data.get("files") if isinstance(data, dict) else None
    return [n for n in names if isinstance(n, str) and n and "/" not in n
            and "\\" not in n and n not in (".", "..")] if isinstance(names, list) else []


def manifest_text(names) -> str:
    """The manifest that lists ``names`` (file names inside the folder)."""
    return json.dumps({"format": "scissorfab/outputs@1",
                       "files": sorted(dict.fromkeys(names))}, indent=1) + "\n"


def write_manifest(folder, names) -> Path:
    from ..atomic import write_text

    return write_text(Path(folder) / MANIFEST, manifest_text(names))


def check_output_folder(folder, *, flag: str, outputs: re.Pattern, inputs=()) -> Path:
    """Refuse an output folder that is special, a file, the root, holds an input, or holds
    files that are not this command's outputs."""
    folder = Path(folder)
    shown = f"{flag} {folder}" if flag else str(folder)
    kind = special_kind(folder)
    if kind:
        raise OutputPathError(Problem(shown, f"is a {kind}, not a folder", Code.FILE))
    if folder.exists() and not folder.is_dir():
        raise OutputPathError(Problem(shown, "is a file, not a folder", Code.FILE))
    resolved = folder.resolve()
    if resolved == Path(resolved.anchor):
        raise OutputPathError(Problem(shown, "is the filesystem's root: name a folder for the "
                                             "outputs", Code.FILE))
    for source in _inputs(inputs):
        try:
            source.resolve().relative_to(resolved)
        except ValueError:
            continue
        raise OutputPathError(Problem(shown, f"holds {source.name}, an input of this run: write "
                                             "the outputs to another folder", Code.FILE))
    if folder.is_dir():
        ours = set(read_manifest(folder))
        # Hidden files (.DS_Store, our manifest) are never written over: no output is hidden.
        foreign = sorted(e.name for e in folder.iterdir()
                         if not e.name.startswith(".") and e.name not in ours
                         and not outputs.fullmatch(e.name))
        if foreign:
            more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            raise OutputPathError(Problem(
                shown, "holds files that are not scissorfab's outputs "
                       f"({', '.join(foreign[:3])}{more}): write to a new or "
                       "empty folder", Code.FILE))
    return folder


def check_default_folder(name: str, *, base="output") -> Path:
    """``base/name``, refused when it would not lie directly inside ``base``."""
    base = Path(base)
    folder = base / name
    if folder.resolve().parent != base.resolve() or name in ("", ".", ".."):
        raise OutputPathError(Problem(
            f"name {name!r}", f"the default output folder {folder} would "
                              f"not lie inside {base}/: give --out or another name", Code.VALUE))
    return folder
