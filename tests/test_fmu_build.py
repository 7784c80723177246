"""Building the plant FMU: validity, contents, exported symbols, rebuild detection, errors."""

import ctypes
import os
import re
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from ptlum import fmu
from ptlum.errors import UsageError
from ptlum.experiments.cli import main as ptlum_main
from ptlum.experiments.paper import paper_case
from ptlum.fmu.build import (
    SOURCE_FILES,
    CompilerNotFoundError,
    FMUBuildError,
    build_fmu,
    fmu_is_current,
)

PACKAGE = Path(fmu.__file__).parent

FMI2_FUNCTIONS = """
GetTypesPlatform GetVersion SetDebugLogging Instantiate FreeInstance SetupExperiment
EnterInitializationMode ExitInitializationMode Terminate Reset GetReal GetInteger GetBoolean
GetString SetReal SetInteger SetBoolean SetString GetFMUstate SetFMUstate FreeFMUstate
SerializedFMUstateSize SerializeFMUstate DeSerializeFMUstate GetDirectionalDerivative
EnterEventMode NewDiscreteStates EnterContinuousTimeMode CompletedIntegratorStep SetTime
SetContinuousStates GetDerivatives GetEventIndicators GetContinuousStates
GetNominalsOfContinuousStates SetRealInputDerivatives GetRealOutputDerivatives DoStep
CancelStep GetStatus GetRealStatus GetIntegerStatus GetBooleanStatus GetStringStatus
""".split()


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    # Every FMU test module asks for the same path: the first builds, the rest find it current.
    return build_fmu(tmp_path_factory.getbasetemp() / "fmu" / "PlanarTwoLink.fmu")


@pytest.fixture
def source_tree(tmp_path):
    """A private copy of the FMU sources, free to edit."""
    root = tmp_path / "fmu-src"
    shutil.copytree(PACKAGE / "src", root / "src")
    shutil.copy(PACKAGE / "modelDescription.xml", root)
    return root


def test_validate_fmu_reports_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_archive_holds_binary_description_and_sources(fmu_path):
    names = set(zipfile.ZipFile(fmu_path).namelist())
    assert {"modelDescription.xml", "binaries/linux64/PlanarTwoLink.so"} <= names
    assert {f"sources/{name}" for name in SOURCE_FILES} <= names


def test_all_fmi2_functions_exported_and_nothing_else(fmu_path, tmp_path):
    with zipfile.ZipFile(fmu_path) as archive:
        library = Path(archive.extract("binaries/linux64/PlanarTwoLink.so", tmp_path))
    dll = ctypes.CDLL(str(library))
    missing = [name for name in FMI2_FUNCTIONS if not hasattr(dll, f"fmi2{name}")]
    assert missing == []
    # The model's own functions are linked with hidden visibility.
    for internal in ("model_derivatives", "model_rk4", "model_substeps", "log_message"):
        assert not hasattr(dll, internal)


def test_guid_and_value_references_agree_between_xml_and_config_header():
    header = (PACKAGE / "src" / "config.h").read_text()
    root = ET.parse(PACKAGE / "modelDescription.xml").getroot()
    assert re.search(r'MODEL_GUID\s+"([^"]+)"', header).group(1) == root.get("guid")
    names = re.search(r"typedef enum \{(.*?)\} ValueReference;", header, re.S).group(1)
    names = re.sub(r"/\*.*?\*/", "", names, flags=re.S)
    enum = [n.strip().split("=")[0].strip() for n in names.split(",") if n.strip()]
    assert enum[0] == "VR_Q1" and "= 1" in names  # the enum counts up from 1
    header_vr = {name: index + 1 for index, name in enumerate(enum)}
    for variable in root.iter("ScalarVariable"):
        symbol = "VR_" + variable.get("name").replace("(", "_").replace(")", "").upper()
        assert header_vr[symbol] == int(variable.get("valueReference")), symbol


def test_default_start_values_are_simulation_one_pendubot():
    root = ET.parse(PACKAGE / "modelDescription.xml").getroot()
    start = {v.get("name"): v[0].get("start") for v in root.iter("ScalarVariable")}
    case = paper_case("sim1_pp")
    for name, value in case.params.as_dict().items():
        assert float(start[name]) == value
    assert (float(start["q1"]), float(start["q2"])) == case.q0
    assert int(start["passive_joint"]) == case.system.passive_joint


def test_unchanged_tree_does_not_rebuild(source_tree, tmp_path):
    out = tmp_path / "out" / "PlanarTwoLink.fmu"
    build_fmu(out, source_dir=source_tree)
    first = out.stat()
    os.utime(source_tree / "src" / "model.c")  # a touch without an edit: content decides
    build_fmu(out, source_dir=source_tree)
    assert out.stat().st_mtime_ns == first.st_mtime_ns and out.stat().st_ino == first.st_ino
    assert fmu_is_current(out, source_dir=source_tree)


@pytest.mark.parametrize("edited", ["src/model.c", "src/config.h", "modelDescription.xml"])
def test_edited_source_rebuilds(source_tree, tmp_path, edited):
    out = tmp_path / "PlanarTwoLink.fmu"
    build_fmu(out, source_dir=source_tree)
    before = out.stat().st_ino
    path = source_tree / edited
    comment = "<!-- edited -->\n" if path.suffix == ".xml" else "/* edited */\n"
    path.write_text(path.read_text() + comment)
    assert not fmu_is_current(out, source_dir=source_tree)
    build_fmu(out, source_dir=source_tree)
    assert out.stat().st_ino != before  # replaced by an atomic rename
    assert fmu_is_current(out, source_dir=source_tree)
    with zipfile.ZipFile(out) as archive:
        assert archive.read(edited.replace("src/", "sources/")).endswith(comment.encode())


def test_force_rebuilds(source_tree, tmp_path):
    out = build_fmu(tmp_path / "PlanarTwoLink.fmu", source_dir=source_tree)
    before = out.stat().st_ino
    build_fmu(out, force=True, source_dir=source_tree)
    assert out.stat().st_ino != before


def test_missing_compiler_says_what_to_install(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(CompilerNotFoundError, match="apt-get install gcc") as caught:
        build_fmu(tmp_path / "PlanarTwoLink.fmu")
    assert isinstance(caught.value, UsageError)  # the CLI exits 2 with the one line
    assert not (tmp_path / "PlanarTwoLink.fmu").exists()


def test_current_fmu_is_used_without_a_compiler(fmu_path, monkeypatch, tmp_path):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert build_fmu(fmu_path) == fmu_path


def test_compile_error_is_reported_and_leaves_no_file(source_tree, tmp_path):
    model = source_tree / "src" / "model.c"
    model.write_text(model.read_text() + "\nint unused_and_broken(void) { return }\n")
    out = tmp_path / "PlanarTwoLink.fmu"
    with pytest.raises(FMUBuildError, match="compiling the FMU failed"):
        build_fmu(out, source_dir=source_tree)
    assert not out.exists() and list(tmp_path.glob("*.part")) == []


def test_warnings_are_errors(source_tree, tmp_path):
    model = source_tree / "src" / "model.c"
    model.write_text(model.read_text() + "\nstatic int never_used(int x) { return x; }\n")
    with pytest.raises(FMUBuildError, match="never_used"):
        build_fmu(tmp_path / "PlanarTwoLink.fmu", source_dir=source_tree)


def test_guid_mismatch_is_refused(source_tree, tmp_path):
    header = source_tree / "src" / "config.h"
    header.write_text(header.read_text().replace("{6d1c", "{0000"))
    with pytest.raises(FMUBuildError, match="GUID"):
        build_fmu(tmp_path / "PlanarTwoLink.fmu", source_dir=source_tree)


def test_ensure_fmu_honours_ptlum_fmu(monkeypatch, fmu_path):
    monkeypatch.setenv("PTLUM_FMU", str(fmu_path))
    assert fmu.default_fmu_path() == fmu_path
    assert fmu.ensure_fmu() == fmu_path


def test_ensure_fmu_falls_back_to_user_cache_when_cwd_is_read_only(monkeypatch, tmp_path):

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("PTLUM_FMU", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert fmu.default_fmu_path() == tmp_path / "build" / "PlanarTwoLink.fmu"
    # As root every folder is writable, so the permission check is stood in for.
    monkeypatch.setattr(fmu.build, "_writable_dir", lambda folder: False)
    assert fmu.default_fmu_path() == tmp_path / "cache" / "ptlum" / "PlanarTwoLink.fmu"


def test_cli_builds_then_reports_up_to_date(tmp_path, capsys):
    out = tmp_path / "cli" / "PlanarTwoLink.fmu"
    assert ptlum_main(["fmu", "build", "--out", str(out)]) == 0
    assert ptlum_main(["fmu", "build", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"built {out}", f"up to date {out}"]


def test_cli_missing_compiler_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert ptlum_main(["fmu", "build", "--out", str(tmp_path / "x.fmu")]) == 2
    assert "apt-get install gcc" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("cmake") is None, reason="fmpy compile needs CMake")
def test_fmpy_compile_rebuilds_from_sources(fmu_path, tmp_path):
    # What an importer on another platform does: rebuild the binary from sources/.
    from fmpy import extract
    from fmpy.build import build_platform_binary

    unzipped = Path(extract(str(fmu_path), unzipdir=tmp_path / "unzipped"))
    (unzipped / "binaries" / "linux64" / "PlanarTwoLink.so").unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipdir=unzipped, build_dir=tmp_path / "cmake")
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as archive:
        for path in unzipped.rglob("*"):
            archive.write(path, path.relative_to(unzipped).as_posix())
    from fmpy import simulate_fmu

    result = simulate_fmu(str(rebuilt), fmi_type="CoSimulation", stop_time=0.1,
                          output_interval=1e-3, start_values={"tau1": 0.5})
    original = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=0.1,
                            output_interval=1e-3, start_values={"tau1": 0.5})
    assert result[-1]["q1"] == pytest.approx(original[-1]["q1"], abs=1e-12)
