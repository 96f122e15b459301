"""Reading input files and writing output files without surprises.

Every file a user names goes through here, so that a bad one is one clear line (the file,
the field, the problem) and a saved file is never destroyed:

- `read_text(path, what)` / `read_bytes(path, what)`: a regular file only (not a directory,
  a device such as /dev/zero or a pipe), at most `limit` bytes, UTF-8 for text; every
  `OSError` (missing, a name too long for the filesystem, no permission) becomes an
  `InputError` naming the file.
- `parse_json(text, source)`: strict JSON - no duplicate keys, no integers of absurd
  length, no nesting deep enough to exhaust the stack. (`NaN`/`Infinity` are read as floats
  so that the field checks, which require finite numbers, can name the field.)
- `check_output(path, option=..., force=..., inputs=...)`: before any work is done, that an
  output can be written: its folder exists, the name is valid, it is not a directory, a
  device or one of the command's inputs, and - unless `force` - it does not exist yet.
- `write_atomic(path, data)`: written to a temporary name in the same folder, synced and
  renamed over `path`, so a crash or a full disk never leaves a half-written file (and the
  temporary is removed on failure). A path that cannot take a file at all is the user's
  input (`UsageError`, exit 2); a full disk or an I/O error once writing has begun is not
  (`OutputError`, exit 1).

(In `planning` because the world-model loader uses it and `planning` imports nothing else;
`scene`, `sessions` and the commands use it too.)
"""

from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path
from typing import Any, Iterable

from planning.errors import DishbotError, InputError, UsageError

MAX_TEXT_BYTES = 16 * 1024 * 1024      # world models, scenarios, params files: far below this
MAX_INT_DIGITS = 30                     # a JSON integer longer than this is not a count or a size


class OutputError(DishbotError):
    """An output could not be written (full disk, I/O error): exit status 1, not a usage error."""

    exit_code = 1


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "file name too long for the filesystem"
    if exc.errno == errno.ENOENT:
        return "no such file"
    return exc.strerror or str(exc)


def _regular_file(path: str | os.PathLike, source: str, limit: int) -> os.stat_result:
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:  # ValueError: an embedded NUL byte
        raise InputError(source, None, _reason(exc) if isinstance(exc, OSError)
                         else "invalid file name") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(source, None, "is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(source, None, "not a regular file (a device, pipe or socket)")
    if st.st_size > limit:
        raise InputError(source, None, f"too large ({st.st_size} bytes; at most {limit})")
    return st


def read_bytes(path: str | os.PathLike, source: str | None = None, *, limit: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of a regular file of at most `limit` bytes; `InputError` otherwise."""
    source = str(path) if source is None else source
    _regular_file(path, source, limit)
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise InputError(source, None, f"cannot read: {_reason(exc)}") from None
    if len(data) > limit:  # it grew while we looked
        raise InputError(source, None, f"too large (more than {limit} bytes)")
    return data


def read_text(path: str | os.PathLike, source: str | None = None, *, limit: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of a regular file (see `read_bytes`)."""
    source = str(path) if source is None else source
    data = read_bytes(path, source, limit=limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(source, None, f"not UTF-8 text (byte {exc.start})") from None


def read_json_file(path: str | os.PathLike, what: str = "file") -> tuple[Any, bytes]:
    """(the parsed value, the file's bytes) of a JSON file: a regular file of at most 16 MB
    (`read_bytes`), UTF-8, strict JSON (`parse_json`); `InputError` naming the file otherwise
    (a missing one: "no such {what}", e.g. "no such params file")."""
    source = str(path)
    try:
        raw = read_bytes(path, source)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(source, None, "not a UTF-8 text file") from None
        return parse_json(text, source), raw
    except InputError as exc:
        if exc.problem == "no such file" and what != "file":
            raise InputError(exc.source, exc.field, f"no such {what}") from None
        raise


def _no_duplicates(source: str):
    def hook(pairs: list[tuple[str, Any]]) -> dict:
        out: dict = {}
        for key, value in pairs:
            if key in out:
                raise InputError(source, key, "appears twice in the same object")
            out[key] = value
        return out
    return hook


def _integer(source: str):
    def hook(text: str) -> int:
        if len(text.lstrip("-")) > MAX_INT_DIGITS:
            raise InputError(source, None, f"an integer of {len(text.lstrip('-'))} digits "
                                           f"(at most {MAX_INT_DIGITS})")
        return int(text)
    return hook


def parse_json(text: str, source: str) -> Any:
    """JSON with the checks above: `InputError(source, field or 'line L column C', problem)`."""
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates(source),
                          parse_int=_integer(source))
    except json.JSONDecodeError as exc:
        raise InputError(source, f"line {exc.lineno} column {exc.colno}",
                         f"invalid JSON: {exc.msg}") from None
    except RecursionError:
        raise InputError(source, None, "nested too deeply (brackets inside brackets "
                                       "hundreds of levels deep)") from None


def dumps_json(value: Any, **kwargs) -> str:
    """json.dumps that refuses NaN and infinities (they are not JSON) with one clear line."""
    try:
        return json.dumps(value, allow_nan=False, **kwargs)
    except ValueError as exc:
        raise OutputError(f"the result holds a value JSON cannot represent ({exc}); "
                          "an input is out of range") from None


# ---- outputs -----------------------------------------------------------------------------


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return os.path.realpath(a) == os.path.realpath(b)


def check_output(path: str | os.PathLike, *, option: str, force: bool = False,
                 inputs: Iterable[str | os.PathLike | None] = (), force_option: str = "--force") -> Path:
    """Check, before any work, that `path` can be written; `UsageError` naming `option` if not.

    Refused: an empty name, a name too long for the filesystem, a missing folder, a
    directory, a device or other non-regular file, one of `inputs` (even with `force`), and
    an existing file unless `force`.
    """
    text = os.fspath(path)
    where = f"{option} {text}" if option else text
    if not text:
        raise UsageError(f"{option}: empty file name")
    p = Path(text)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        name_max = os.pathconf(folder if folder.is_dir() else ".", "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    if len(p.name.encode("utf-8", "surrogateescape")) > name_max:
        raise UsageError(f"{where}: file name too long for the filesystem (at most {name_max} bytes)")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
    except (OSError, ValueError) as exc:
        if isinstance(exc, OSError) and exc.errno == errno.ENOTDIR:
            raise UsageError(f"{where}: {folder} is not a folder") from None
        raise UsageError(f"{where}: {_reason(exc) if isinstance(exc, OSError) else 'invalid file name'}") from None
    if not folder.is_dir():
        raise UsageError(f"{where}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{where}: the folder {folder} is not writable")
    _probe_folder(folder, where)
    for source in inputs:
        if source is not None and Path(os.fspath(source)).exists() and _same_file(p, Path(os.fspath(source))):
            raise UsageError(f"{where}: that is an input of this command; refusing to write onto it")
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise UsageError(f"{where}: is a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise UsageError(f"{where}: not a regular file (a device, pipe or socket); "
                             "dishbot writes only regular files")
        if not force:
            raise UsageError(f"{where}: the file exists; pass {force_option} to overwrite it")
    return p


# errno values of a write that started and could not finish: the machine's fault, exit 1
# (every other failure to create or write an output is the path the user named: exit 2).
_MID_WRITE = {errno.ENOSPC, errno.EIO, errno.EDQUOT, errno.EFBIG}


def _probe_folder(folder: Path, where: str) -> None:
    """Create and remove a file in `folder`: the one sure test that an output can be made
    there (os.access says yes to root for /proc and for a read-only mount)."""
    probe = folder / f".dishbot-probe.{os.getpid()}.tmp"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return
    except OSError as exc:
        if exc.errno in _MID_WRITE:  # a full disk: the write itself will say so (exit 1)
            return
        why = "it does not take new files" if exc.errno == errno.ENOENT else _reason(exc)
        raise UsageError(f"{where}: cannot create a file in the folder {folder} ({why})") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_atomic(path: str | os.PathLike, data: bytes | str, *, what: str = "the file") -> None:
    """Write `data` to a temporary file in `path`'s folder, sync it and rename it over `path`.

    Nothing is left behind on failure: a full disk or an I/O error removes the temporary and
    raises `OutputError` ('cannot write PATH: reason'); an existing `path` stays as it was.
    """
    p = Path(path)
    tmp = _temporary(p)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    except OSError as exc:
        if exc.errno not in _MID_WRITE:  # the path the user named cannot take a file: exit 2
            raise UsageError(f"cannot write {what} {p}: {_reason(exc)}") from None
        raise OutputError(f"cannot write {what} {p}: {_reason(exc)}") from None
    try:
        try:
            view = memoryview(payload)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise OutputError(f"cannot write {what} {p}: {_reason(exc)}") from None
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
