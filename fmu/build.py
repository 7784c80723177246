"""Compile the plant FMU from ``fmu/src`` and zip it, only when something changed.

The FMU (``PlanarTwoLink.fmu``) holds::

    modelDescription.xml
    binaries/<platform>/PlanarTwoLink.so      one binary, Model Exchange and Co-Simulation
    sources/config.h model.h model.c fmi2.c   so that `fmpy compile` rebuilds it elsewhere
    sources/ptlum_build.json                  what this binary was built from (see below)

``ptlum_build.json`` records a SHA-256 of the sources, the model description and
the FMI headers (``sources_sha256``) and a SHA-256 of the compiler and its flags
(``toolchain_sha256``). An FMU is current when both match: content decides, not
modification times, so a checkout that only touches files does not rebuild.
Without a compiler an FMU whose sources match is still used.

Where the FMU goes: ``build_fmu()`` writes ``build/PlanarTwoLink.fmu`` under the
current directory unless told otherwise. ``ensure_fmu()``, which experiments
call, uses ``$PTLUM_FMU`` if set, else that same path when its folder is
writable, else ``$XDG_CACHE_HOME/ptlum/PlanarTwoLink.fmu`` (``~/.cache/ptlum``).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

from ptlum.atomic import atomic_path
from ptlum.errors import UsageError

__all__ = [
    "MODEL_IDENTIFIER", "FMU_FILENAME", "DEFAULT_FMU_PATH", "CFLAGS", "SOURCE_FILES",
    "CompilerNotFoundError", "FMUBuildError",
    "build_fmu", "ensure_fmu", "fmu_is_current", "default_fmu_path", "find_compiler",
]

MODEL_IDENTIFIER = "PlanarTwoLink"
FMU_FILENAME = f"{MODEL_IDENTIFIER}.fmu"
#: Where ``build_fmu`` writes when given no path (relative to the current directory).
DEFAULT_FMU_PATH = Path("build") / FMU_FILENAME

#: Files of ``fmu/src`` that go into the binary and into ``sources/``.
SOURCE_FILES = ("config.h", "model.h", "model.c", "fmi2.c")
_C_FILES = ("model.c", "fmi2.c")
_FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: -ffp-contract=off: no fused multiply-add, so the arithmetic is that of the
#: native stepper; hidden visibility: only the fmi2 functions are exported.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off",
          "-Wall", "-Wextra", "-Werror")
_LDFLAGS = ("-shared", "-lm")
_STAMP_MEMBER = "sources/ptlum_build.json"
_PACKAGE_DIR = Path(__file__).resolve().parent


class CompilerNotFoundError(UsageError):
    """No C compiler on this machine: the FMU cannot be built."""


class FMUBuildError(UsageError):
    """The C compiler failed, or the sources are inconsistent."""


def _binary_location() -> tuple[str, str]:
    """FMI 2.0 platform folder and shared-library suffix of this machine."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("linux"):
        return f"linux{bits}", ".so"
    if sys.platform == "darwin":
        return f"darwin{bits}", ".dylib"
    raise FMUBuildError(
        f"building the FMU is supported on Linux and macOS, not {platform.system()}; "
        f"run `fmpy compile {FMU_FILENAME}` (CMake) on this machine instead")


def _fmi2_header_dir() -> Path:
    # Found without importing fmpy: that import costs a quarter of a second.
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise FMUBuildError("the fmpy package is not installed (pip install fmpy); "
                            "the FMU is compiled against the FMI 2.0 headers it ships")
    headers = Path(next(iter(spec.submodule_search_locations))) / "c-code"
    missing = [h for h in _FMI2_HEADERS if not (headers / h).is_file()]
    if missing:
        raise FMUBuildError(f"fmpy's FMI 2.0 headers are missing from {headers}: "
                            f"{', '.join(missing)}")
    return headers


def find_compiler() -> str | None:
    """The C compiler to use: ``$CC``, else the first of cc, gcc, clang on PATH.

    Returns
    -------
    str or None
        Absolute path of the compiler, or None when there is none.

    Examples
    --------
    >>> find_compiler() is None or find_compiler().startswith("/")
    True
    """
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in candidates:
        found = shutil.which(name)
        if found:
            return found
    return None


def _require_compiler() -> str:
    compiler = find_compiler()
    if compiler is None:
        looked = f"$CC={os.environ['CC']!r}" if os.environ.get("CC") else "cc, gcc, clang"
        raise CompilerNotFoundError(
            f"no C compiler found (looked for {looked}); the plant FMU is compiled from C on "
            "first use. Install one, e.g. `apt-get install gcc` (Debian/Ubuntu), "
            "`dnf install gcc` (Fedora) or `xcode-select --install` (macOS)")
    return compiler


def _source_root(source_dir: str | os.PathLike | None) -> Path:
    return _PACKAGE_DIR if source_dir is None else Path(source_dir).resolve()


def _sources_sha256(root: Path) -> str:
    digest = hashlib.sha256()
    files = [root / "src" / name for name in SOURCE_FILES] + [root / "modelDescription.xml"]
    files += [_fmi2_header_dir() / name for name in _FMI2_HEADERS]
    for path in files:
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise FMUBuildError(f"cannot read FMU source {path}: {exc}") from None
        digest.update(path.name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return digest.hexdigest()


def _toolchain_sha256(compiler: str) -> str:
    # The resolved path names the compiler's version on most systems
    # (/usr/bin/cc -> x86_64-linux-gnu-gcc-12); running it to ask would cost
    # a process start on every check.
    described = [os.path.realpath(compiler), *CFLAGS, *_LDFLAGS]
    return hashlib.sha256("\0".join(described).encode()).hexdigest()


def _read_stamp(path: Path) -> dict | None:
    try:
        with zipfile.ZipFile(path) as archive:
            return json.loads(archive.read(_STAMP_MEMBER))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def fmu_is_current(path: str | os.PathLike = DEFAULT_FMU_PATH, *,
                   source_dir: str | os.PathLike | None = None) -> bool:
    """Whether the FMU at ``path`` was built from the current sources and toolchain.

    Parameters
    ----------
    path : path-like, default ``build/PlanarTwoLink.fmu``
    source_dir : path-like, optional
        A folder laid out like the ``fmu`` package (``src/``, ``modelDescription.xml``);
        default: the installed package.

    Returns
    -------
    bool
        False when the file is missing, unreadable, built by something else, or built
        from other sources or (when a compiler is present) another compiler or flags.

    Examples
    --------
    >>> fmu_is_current("/nonexistent/PlanarTwoLink.fmu")
    False
    """
    stamp = _read_stamp(Path(path))
    if stamp is None or stamp.get("sources_sha256") != _sources_sha256(_source_root(source_dir)):
        return False
    compiler = find_compiler()
    return compiler is None or stamp.get("toolchain_sha256") == _toolchain_sha256(compiler)


def _guid(text: str, pattern: str, where: str) -> str:
    match = re.search(pattern, text)
    if not match:
        raise FMUBuildError(f"no GUID found in {where}")
    return match.group(1)


def _check_guids(root: Path) -> None:
    xml_guid = _guid((root / "modelDescription.xml").read_text(), r'\bguid="([^"]+)"',
                     "modelDescription.xml")
    c_guid = _guid((root / "src" / "config.h").read_text(), r'#define\s+MODEL_GUID\s+"([^"]+)"',
                   "src/config.h")
    if xml_guid != c_guid:
        raise FMUBuildError(f"GUID of modelDescription.xml ({xml_guid}) differs from "
                            f"MODEL_GUID in src/config.h ({c_guid})")


@contextlib.contextmanager
def _build_lock(out: Path) -> Iterator[None]:
    """Serialise builds of one output between processes (sweep workers start together)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: the atomic rename alone keeps the file whole
        yield
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.parent / f".{out.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _compile_and_zip(root: Path, out: Path, compiler: str) -> None:
    platform_dir, suffix = _binary_location()
    headers = _fmi2_header_dir()
    with tempfile.TemporaryDirectory(prefix="ptlum-fmu-") as scratch:
        library = Path(scratch) / f"{MODEL_IDENTIFIER}{suffix}"
        command = [compiler, *CFLAGS, "-I", str(headers),
                   *(str(root / "src" / name) for name in _C_FILES),
                   "-o", str(library), *_LDFLAGS]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=300)
        except OSError as exc:
            raise FMUBuildError(f"cannot run the C compiler {compiler}: {exc}") from None
        if done.returncode != 0:
            raise FMUBuildError(f"compiling the FMU failed:\n  {' '.join(command)}\n"
                                f"{done.stderr.strip()}")
        stamp = {
            "model_identifier": MODEL_IDENTIFIER,
            "sources_sha256": _sources_sha256(root),
            "toolchain_sha256": _toolchain_sha256(compiler),
            "compiler": os.path.realpath(compiler),
            "command": command[:1] + list(CFLAGS) + ["-I", "<fmpy>/c-code"]
                       + list(_C_FILES) + ["-o", library.name, *_LDFLAGS],
        }
        with atomic_path(out) as part:
            with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as archive:
                archive.write(root / "modelDescription.xml", "modelDescription.xml")
                archive.write(library, f"binaries/{platform_dir}/{library.name}")
                for name in SOURCE_FILES:
                    archive.write(root / "src" / name, f"sources/{name}")
                archive.writestr(_STAMP_MEMBER, json.dumps(stamp, indent=2) + "\n")


def build_fmu(out: str | os.PathLike | None = None, force: bool = False, *,
              source_dir: str | os.PathLike | None = None) -> Path:
    """Compile and zip the plant FMU unless an identical one is already at ``out``.

    Parameters
    ----------
    out : path-like, optional
        Where to write the ``.fmu`` (default ``build/PlanarTwoLink.fmu`` under the current
        directory). Written atomically: a reader never sees half a file.
    force : bool, default False
        Rebuild even when the FMU is current.
    source_dir : path-like, optional
        A folder laid out like the ``fmu`` package (``src/*.c``, ``src/*.h``,
        ``modelDescription.xml``); default: the installed package. For tests.

    Returns
    -------
    Path
        Absolute path of the FMU.

    Raises
    ------
    CompilerNotFoundError
        No C compiler (a :class:`~ptlum.errors.UsageError`: the CLI exits 2).
    FMUBuildError
        The compiler failed, the output cannot be written, or the sources disagree.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = build_fmu(pathlib.Path(tempfile.mkdtemp()) / "PlanarTwoLink.fmu")
    >>> path.name
    'PlanarTwoLink.fmu'
    """
    out = Path(DEFAULT_FMU_PATH if out is None else out).expanduser().resolve()
    root = _source_root(source_dir)
    try:
        with _build_lock(out):
            if not force and fmu_is_current(out, source_dir=root):
                return out
            compiler = _require_compiler()
            _check_guids(root)
            _compile_and_zip(root, out, compiler)
    except OSError as exc:
        raise FMUBuildError(f"cannot write the FMU to {out}: {exc}") from None
    return out


def _user_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "ptlum"


def _writable_dir(folder: Path) -> bool:
    # The nearest existing ancestor decides whether the folder can be made.
    while not folder.exists():
        if folder.parent == folder:
            return False
        folder = folder.parent
    return folder.is_dir() and os.access(folder, os.W_OK | os.X_OK)


def default_fmu_path() -> Path:
    """Where :func:`ensure_fmu` keeps the FMU when not told.

    Returns
    -------
    Path
        ``$PTLUM_FMU`` if set; else ``build/PlanarTwoLink.fmu`` under the current directory
        if that folder is writable (or the FMU there is current); else the user cache,
        ``$XDG_CACHE_HOME/ptlum/PlanarTwoLink.fmu`` (default ``~/.cache/ptlum``).

    Examples
    --------
    >>> default_fmu_path().name
    'PlanarTwoLink.fmu'
    """
    if os.environ.get("PTLUM_FMU"):
        return Path(os.environ["PTLUM_FMU"]).expanduser().resolve()
    local = DEFAULT_FMU_PATH.resolve()
    if _writable_dir(local.parent) or fmu_is_current(local):
        return local
    return _user_cache_dir() / FMU_FILENAME


def ensure_fmu(path: str | os.PathLike | None = None) -> Path:
    """The path of a current plant FMU, building it first if needed.

    Experiments call this, so that nobody has to run ``ptlum fmu build`` by hand.

    Parameters
    ----------
    path : path-like, optional
        Where the FMU lives (default :func:`default_fmu_path`).

    Returns
    -------
    Path
        Absolute path of an FMU built from the current sources.

    Raises
    ------
    CompilerNotFoundError, FMUBuildError
        As :func:`build_fmu`.

    Examples
    --------
    >>> ensure_fmu().suffix
    '.fmu'
    """
    return build_fmu(default_fmu_path() if path is None else path)
