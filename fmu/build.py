"""Compile the plant FMU from ``fmu/src`` and zip it, only when something changed.

One C model, two FMI versions (``fmi_version=2``, the default, or ``3``). The FMU
(``PlanarTwoLink.fmu`` for FMI 2.0, ``PlanarTwoLink-fmi3.fmu`` for FMI 3.0) holds::

    modelDescription.xml                      fmu/modelDescription.xml or modelDescription3.xml
    binaries/<platform>/PlanarTwoLink.so      one binary, Model Exchange and Co-Simulation
    sources/config.h model.h model.c          the model, shared by both versions
    sources/fmu_common.h fmu_common.c         the FMI logic both layers share
    sources/fmi2.c or sources/fmi3.c          the layer of the FMU's version
    sources/buildDescription.xml              FMI 3.0 only: what `fmpy compile` builds
    sources/ptlum_build.json                  what this binary was built from (see below)

``<platform>`` is ``linux64``/``darwin64`` (FMI 2.0) or ``x86_64-linux``,
``aarch64-linux``, ``x86_64-darwin``, ``aarch64-darwin`` (FMI 3.0). FMI 2.0's
``fmpy compile`` reads the source files from the model description's
``<SourceFiles>``, FMI 3.0's from ``sources/buildDescription.xml``.

``ptlum_build.json`` records a SHA-256 of the sources, the model description and
the FMI headers (``sources_sha256``) and a SHA-256 of the compiler and its flags
(``toolchain_sha256``). An FMU is current when both match: content decides, not
modification times, so a checkout that only touches files does not rebuild.
Without a compiler an FMU whose sources match is still used.

Where the FMU goes: ``build_fmu()`` writes ``build/PlanarTwoLink.fmu`` (FMI 3.0:
``build/PlanarTwoLink-fmi3.fmu``) under the current directory unless told
otherwise. ``ensure_fmu()``, which experiments call, uses ``$PTLUM_FMU``
(FMI 3.0: ``$PTLUM_FMU3``) if set, else that same path when its folder is
writable, else the same file name under ``$XDG_CACHE_HOME/ptlum`` (``~/.cache/ptlum``).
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
from dataclasses import dataclass
from pathlib import Path

from ptlum.atomic import atomic_path
from ptlum.errors import UsageError

__all__ = [
    "MODEL_IDENTIFIER", "FMU_FILENAME", "FMU3_FILENAME", "DEFAULT_FMU_PATH", "DEFAULT_FMU3_PATH",
    "CFLAGS", "SOURCE_FILES", "SOURCE_FILES_FMI3", "FMI_VERSIONS",
    "CompilerNotFoundError", "FMUBuildError", "UnsupportedFMIVersionError",
    "build_fmu", "ensure_fmu", "fmu_is_current", "default_fmu_path", "find_compiler",
    "check_fmi_version",
]

MODEL_IDENTIFIER = "PlanarTwoLink"
#: The FMI versions the plant FMU is exported in.
FMI_VERSIONS = (2, 3)
FMU_FILENAME = f"{MODEL_IDENTIFIER}.fmu"
FMU3_FILENAME = f"{MODEL_IDENTIFIER}-fmi3.fmu"
#: Where ``build_fmu`` writes when given no path (relative to the current directory).
DEFAULT_FMU_PATH = Path("build") / FMU_FILENAME
DEFAULT_FMU3_PATH = Path("build") / FMU3_FILENAME

_SHARED_SOURCES = ("config.h", "model.h", "model.c", "fmu_common.h", "fmu_common.c")
#: Files of ``fmu/src`` that go into the FMI 2.0 binary and into its ``sources/``.
SOURCE_FILES = (*_SHARED_SOURCES, "fmi2.c")
#: The same for FMI 3.0: the model and the shared FMI logic, then the FMI 3.0 layer.
SOURCE_FILES_FMI3 = (*_SHARED_SOURCES, "fmi3.c")
_STAMP_MEMBER = "sources/ptlum_build.json"
_BUILD_DESCRIPTION_MEMBER = "sources/buildDescription.xml"


@dataclass(frozen=True)
class _Flavour:
    """What differs between the FMI 2.0 and the FMI 3.0 export of the one model."""

    fmi_version: int
    description: str            # the model description in the package folder
    source_files: tuple[str, ...]
    headers: tuple[str, ...]    # fmpy's FMI headers the binary is compiled against
    filename: str
    token_attribute: str        # the model description's attribute for the token ...
    token_define: str           # ... and config.h's define that must equal it
    environment: str            # the variable that names the FMU for ensure_fmu

    @property
    def c_files(self) -> tuple[str, ...]:
        return tuple(name for name in self.source_files if name.endswith(".c"))


_FLAVOURS = {
    2: _Flavour(2, "modelDescription.xml", SOURCE_FILES,
                ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                FMU_FILENAME, "guid", "MODEL_GUID", "PTLUM_FMU"),
    3: _Flavour(3, "modelDescription3.xml", SOURCE_FILES_FMI3,
                ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
                FMU3_FILENAME, "instantiationToken", "MODEL_INSTANTIATION_TOKEN", "PTLUM_FMU3"),
}
#: -ffp-contract=off: no fused multiply-add, so the arithmetic is that of the
#: native stepper; hidden visibility: only the fmi2 functions are exported.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off",
          "-Wall", "-Wextra", "-Werror")
_LDFLAGS = ("-shared", "-lm")
_PACKAGE_DIR = Path(__file__).resolve().parent


class CompilerNotFoundError(UsageError):
    """No C compiler on this machine: the FMU cannot be built."""


class FMUBuildError(UsageError):
    """The C compiler failed, or the sources are inconsistent."""


class UnsupportedFMIVersionError(UsageError, ValueError):
    """An FMI version the plant FMU is not exported in (a ValueError too)."""


def check_fmi_version(fmi_version) -> int:
    """``fmi_version`` if the plant FMU is exported in it (2 or 3), else an error naming it.

    Examples
    --------
    >>> check_fmi_version(3)
    3
    >>> check_fmi_version("3.0")
    Traceback (most recent call last):
    ...
    ptlum.fmu.build.UnsupportedFMIVersionError: unsupported FMI version '3.0'; expected 2 or 3
    """
    if isinstance(fmi_version, bool) or fmi_version not in FMI_VERSIONS:
        raise UnsupportedFMIVersionError(f"unsupported FMI version {fmi_version!r}; "
                                         "expected 2 or 3")
    return int(fmi_version)


def _flavour(fmi_version) -> _Flavour:
    return _FLAVOURS[check_fmi_version(fmi_version)]


def _binary_location(fmi_version: int = 2) -> tuple[str, str]:
    """Platform folder of the FMI version and shared-library suffix of this machine."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("linux"):
        system, suffix = "linux", ".so"
    elif sys.platform == "darwin":
        system, suffix = "darwin", ".dylib"
    else:
        raise FMUBuildError(
            f"building the FMU is supported on Linux and macOS, not {platform.system()}; "
            f"run `fmpy compile {_flavour(fmi_version).filename}` (CMake) on this machine "
            "instead")
    if fmi_version == 2:
        return f"{system}{bits}", suffix
    machine = platform.machine().lower()
    architecture = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if architecture not in ("x86_64", "aarch64"):
        raise FMUBuildError(f"no FMI 3.0 platform tuple for the machine {machine!r}; "
                            "expected x86_64 or aarch64")
    return f"{architecture}-{system}", suffix


def _fmi_header_dir(fmi_version: int = 2) -> Path:
    # Found without importing fmpy: that import costs a quarter of a second.
    version = f"FMI {fmi_version}.0"
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise FMUBuildError("the fmpy package is not installed (pip install fmpy); "
                            f"the FMU is compiled against the {version} headers it ships")
    headers = Path(next(iter(spec.submodule_search_locations))) / "c-code"
    missing = [h for h in _flavour(fmi_version).headers if not (headers / h).is_file()]
    if missing:
        raise FMUBuildError(f"fmpy's {version} headers are missing from {headers}: "
                            f"{', '.join(missing)}")
    return headers


def _build_description(flavour: _Flavour) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 FMU: what `fmpy compile` builds.

    Written from the source list rather than kept as a file, so that the two cannot
    disagree; the language is the ``-std`` of :data:`CFLAGS`.
    """
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in flavour.c_files)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">\n'
            f'    <SourceFileSet language="C99">\n{files}\n    </SourceFileSet>\n'
            f'  </BuildConfiguration>\n'
            f'</fmiBuildDescription>\n').encode()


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


def _sources_sha256(root: Path, flavour: _Flavour) -> str:
    digest = hashlib.sha256()
    files = [root / "src" / name for name in flavour.source_files]
    files += [root / flavour.description]
    files += [_fmi_header_dir(flavour.fmi_version) / name for name in flavour.headers]
    for path in files:
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise FMUBuildError(f"cannot read FMU source {path}: {exc}") from None
        digest.update(path.name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    if flavour.fmi_version == 3:   # written by this module, and part of the FMU
        digest.update(_build_description(flavour))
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


def fmu_is_current(path: str | os.PathLike | None = None, *,
                   source_dir: str | os.PathLike | None = None, fmi_version: int = 2) -> bool:
    """Whether the FMU at ``path`` was built from the current sources and toolchain.

    Parameters
    ----------
    path : path-like, default ``build/PlanarTwoLink.fmu`` (FMI 3.0: ``-fmi3.fmu``)
    source_dir : path-like, optional
        A folder laid out like the ``fmu`` package (``src/``, ``modelDescription.xml``,
        ``modelDescription3.xml``); default: the installed package.
    fmi_version : {2, 3}, default 2
        The FMI version the FMU must be of.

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
    flavour = _flavour(fmi_version)
    stamp = _read_stamp(Path(_default_out(flavour) if path is None else path))
    if stamp is None or stamp.get("fmi_version", 2) != flavour.fmi_version:
        return False
    if stamp.get("sources_sha256") != _sources_sha256(_source_root(source_dir), flavour):
        return False
    compiler = find_compiler()
    return compiler is None or stamp.get("toolchain_sha256") == _toolchain_sha256(compiler)


def _default_out(flavour: _Flavour) -> Path:
    return DEFAULT_FMU_PATH if flavour.fmi_version == 2 else DEFAULT_FMU3_PATH


def _token(text: str, pattern: str, what: str, where: str) -> str:
    match = re.search(pattern, text)
    if not match:
        raise FMUBuildError(f"no {what} found in {where}")
    return match.group(1)


def _check_guids(root: Path, flavour: _Flavour) -> None:
    """The model description's GUID (FMI 3.0: instantiation token) must be config.h's."""
    what = "GUID" if flavour.fmi_version == 2 else "instantiation token"
    xml_token = _token((root / flavour.description).read_text(),
                       rf'\b{flavour.token_attribute}="([^"]+)"', what, flavour.description)
    c_token = _token((root / "src" / "config.h").read_text(),
                     rf'#define\s+{flavour.token_define}\s+"([^"]+)"', what, "src/config.h")
    if xml_token != c_token:
        raise FMUBuildError(f"{what} of {flavour.description} ({xml_token}) differs from "
                            f"{flavour.token_define} in src/config.h ({c_token})")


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


def _compile_and_zip(root: Path, out: Path, compiler: str, flavour: _Flavour) -> None:
    platform_dir, suffix = _binary_location(flavour.fmi_version)
    headers = _fmi_header_dir(flavour.fmi_version)
    with tempfile.TemporaryDirectory(prefix="ptlum-fmu-") as scratch:
        library = Path(scratch) / f"{MODEL_IDENTIFIER}{suffix}"
        command = [compiler, *CFLAGS, "-I", str(headers),
                   *(str(root / "src" / name) for name in flavour.c_files),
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
            "fmi_version": flavour.fmi_version,
            "sources_sha256": _sources_sha256(root, flavour),
            "toolchain_sha256": _toolchain_sha256(compiler),
            "compiler": os.path.realpath(compiler),
            "command": command[:1] + list(CFLAGS) + ["-I", "<fmpy>/c-code"]
                       + list(flavour.c_files) + ["-o", library.name, *_LDFLAGS],
        }
        with atomic_path(out) as part:
            with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as archive:
                archive.write(root / flavour.description, "modelDescription.xml")
                archive.write(library, f"binaries/{platform_dir}/{library.name}")
                for name in flavour.source_files:
                    archive.write(root / "src" / name, f"sources/{name}")
                if flavour.fmi_version == 3:
                    archive.writestr(_BUILD_DESCRIPTION_MEMBER, _build_description(flavour))
                archive.writestr(_STAMP_MEMBER, json.dumps(stamp, indent=2) + "\n")


def build_fmu(out: str | os.PathLike | None = None, force: bool = False, *,
              source_dir: str | os.PathLike | None = None, fmi_version: int = 2) -> Path:
    """Compile and zip the plant FMU unless an identical one is already at ``out``.

    Parameters
    ----------
    out : path-like, optional
        Where to write the ``.fmu`` (default ``build/PlanarTwoLink.fmu``, FMI 3.0
        ``build/PlanarTwoLink-fmi3.fmu``, under the current directory). Written
        atomically: a reader never sees half a file.
    force : bool, default False
        Rebuild even when the FMU is current.
    source_dir : path-like, optional
        A folder laid out like the ``fmu`` package (``src/*.c``, ``src/*.h``,
        ``modelDescription.xml``, ``modelDescription3.xml``); default: the installed
        package. For tests.
    fmi_version : {2, 3}, default 2
        The FMI version of the FMU: the same model and variables either way.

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
    UnsupportedFMIVersionError
        ``fmi_version`` is neither 2 nor 3 (also a ValueError).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = build_fmu(pathlib.Path(tempfile.mkdtemp()) / "PlanarTwoLink.fmu")
    >>> path.name
    'PlanarTwoLink.fmu'
    >>> build_fmu(pathlib.Path(tempfile.mkdtemp()) / "PlanarTwoLink-fmi3.fmu",
    ...           fmi_version=3).name
    'PlanarTwoLink-fmi3.fmu'
    """
    flavour = _flavour(fmi_version)
    out = Path(_default_out(flavour) if out is None else out).expanduser().resolve()
    root = _source_root(source_dir)
    try:
        with _build_lock(out):
            if not force and fmu_is_current(out, source_dir=root, fmi_version=fmi_version):
                return out
            compiler = _require_compiler()
            _check_guids(root, flavour)
            _compile_and_zip(root, out, compiler, flavour)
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


def default_fmu_path(fmi_version: int = 2) -> Path:
    """Where :func:`ensure_fmu` keeps the FMU when not told.

    Parameters
    ----------
    fmi_version : {2, 3}, default 2

    Returns
    -------
    Path
        ``$PTLUM_FMU`` (FMI 3.0: ``$PTLUM_FMU3``) if set; else ``build/PlanarTwoLink.fmu``
        (FMI 3.0: ``build/PlanarTwoLink-fmi3.fmu``) under the current directory if that
        folder is writable (or the FMU there is current); else the same file name in the
        user cache, ``$XDG_CACHE_HOME/ptlum`` (default ``~/.cache/ptlum``).

    Examples
    --------
    >>> default_fmu_path().name
    'PlanarTwoLink.fmu'
    """
    flavour = _flavour(fmi_version)
    if os.environ.get(flavour.environment):
        return Path(os.environ[flavour.environment]).expanduser().resolve()
    local = _default_out(flavour).resolve()
    if _writable_dir(local.parent) or fmu_is_current(local, fmi_version=fmi_version):
        return local
    return _user_cache_dir() / flavour.filename


def ensure_fmu(path: str | os.PathLike | None = None, fmi_version: int = 2) -> Path:
    """The path of a current plant FMU, building it first if needed.

    Experiments call this, so that nobody has to run ``ptlum fmu build`` by hand.

    Parameters
    ----------
    path : path-like, optional
        Where the FMU lives (default :func:`default_fmu_path` of ``fmi_version``).
    fmi_version : {2, 3}, default 2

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
    return build_fmu(default_fmu_path(fmi_version) if path is None else path,
                     fmi_version=fmi_version)
