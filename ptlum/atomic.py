"""Atomic output: files and whole folders are written under a temporary name beside
their target and renamed into place only when complete, so an interrupted or failed
command never leaves a file (or a run folder) that looks finished.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Collection, Iterator
from pathlib import Path

from .errors import UsageError

__all__ = ["atomic_path", "write_text_atomic", "write_bytes_atomic", "check_writable_folder",
           "check_replaceable", "assembled_folder"]


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto ``target`` on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed
    and ``target`` is left as it was, so no half-written file ever carries the
    final name.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_path(out) as tmp:
    ...     _ = tmp.write_text("done")
    >>> out.read_text()
    'done'
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    tmp = Path(name)
    # mkstemp creates 0600; give the result the permissions a plain open() would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(target: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``target`` atomically; return the target path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)


def write_bytes_atomic(target: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``target`` atomically; return the target path."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def check_writable_folder(folder: str | os.PathLike, what: str) -> Path:
    """Check, before any work, that ``folder`` can be written (or created): nothing is made.

    Parameters
    ----------
    folder : path-like
    what : str
        How the folder was given (e.g. ``"--out"``), for the message.

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        Naming the folder and why it cannot be written.

    Examples
    --------
    >>> check_writable_folder("/proc/ptlum", "--out")
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: --out /proc/ptlum: cannot write there (No such file or directory)
    """
    folder = Path(folder)
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{what} {folder}: {existing} is a file, not a folder")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".ptlum-probe-"):
            pass
    except OSError as exc:
        raise UsageError(f"{what} {folder}: cannot write there ({exc.strerror})") from None
    return folder


def check_replaceable(target: str | os.PathLike, owned: Collection[str], what: str) -> Path:
    """Refuse to replace a folder that holds anything ptlum did not write there.

    Parameters
    ----------
    target : path-like
    owned : collection of str
        The entry names a folder of this kind holds (e.g. a run's ``plan.json`` ...).
    what : str
        How the folder was given, for the message.

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        ``target`` is a file, or a folder with an entry not in ``owned``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "notes.txt").write_text("mine")
    >>> check_replaceable(folder, {"summary.json"}, "--out")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: --out ...: the folder holds notes.txt, which ptlum did not write; \
choose another folder (ptlum replaces only its own)
    """
    target = Path(target)
    if target.name in ("", ".", ".."):
        # Its temporary twin would have to sit inside it, or beside the current folder.
        raise UsageError(f"{what} {target}: name the folder itself, not {str(target)!r}")
    if target.exists() and not target.is_dir():
        raise UsageError(f"{what} {target} is a file, not a folder")
    if target.is_dir():
        foreign = sorted(e.name for e in target.iterdir() if e.name not in owned)
        if foreign:
            raise UsageError(f"{what} {target}: the folder holds {foreign[0]}, which ptlum did "
                             f"not write; choose another folder (ptlum replaces only its own)")
    return target


@contextlib.contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM over a few renames: the folder they complete is whole.

    An interruption that arrives meanwhile is dropped, not raised afterwards: the
    work it would have stopped is done by then. Only the main thread has handlers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, lambda *_: None) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


@contextlib.contextmanager
def assembled_folder(target: str | os.PathLike, owned: Collection[str] = (),
                     what: str = "folder") -> Iterator[Path]:
    """Yield a new temporary folder beside ``target``; swap it in when the block ends well.

    The folder is assembled under a hidden temporary name. If the block raises (a
    failure, Ctrl-C), the temporary folder and any parent folder made for it are
    removed and ``target`` is left as it was. If it ends normally, the finished
    folder replaces ``target`` (an older one, if any, is moved aside first and then
    deleted), so ``target`` is always either the old folder, absent, or the new one.

    Parameters
    ----------
    target : path-like
    owned : collection of str
        What an existing ``target`` may hold to be replaced (:func:`check_replaceable`).
    what : str
        How the folder was given, for messages.

    Yields
    ------
    Path
        The temporary folder to write into.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> run = pathlib.Path(tempfile.mkdtemp()) / "runs" / "case"
    >>> with assembled_folder(run, {"a.txt"}) as tmp:
    ...     _ = (tmp / "a.txt").write_text("done")
    >>> sorted(p.name for p in run.iterdir())
    ['a.txt']
    """
    target = Path(target)
    check_replaceable(target, owned, what)
    made = []                          # parent folders this call creates, deepest last
    parent = target.parent
    while not parent.exists():
        made.append(parent)
        parent = parent.parent
    for folder in reversed(made):
        folder.mkdir()
    tmp, committed = None, False
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".part",
                                    dir=target.parent))
        # mkdtemp makes 0700; give the folder what a plain mkdir would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        yield tmp
        check_replaceable(target, owned, what)
        with _interrupts_held():
            old = None
            try:
                if target.exists():
                    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old",
                                                dir=target.parent))
                    os.replace(target, old / target.name)
                os.replace(tmp, target)
            except BaseException:
                if old is not None and (old / target.name).exists():
                    os.replace(old / target.name, target)
                raise
            finally:
                if old is not None and not (old / target.name).exists():
                    shutil.rmtree(old, ignore_errors=True)
            committed = True
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    finally:
        if not committed:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            for folder in made:                       # deepest first
                with contextlib.suppress(OSError):
                    folder.rmdir()
