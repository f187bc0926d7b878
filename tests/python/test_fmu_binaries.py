"""The shared libraries inside both packaged FMUs, as a user who unpacks the .fmu
sees them: they load on glibc 2.17 and later (manylinux2014), export the 34
functions of the FMI 2.0 Co-Simulation API and nothing else, and are stripped,
their debug info beside the .fmu (target/fmu/<Model>.debug). The same for the
win64 DLLs, read with pefile: x86-64 PE, the 34 functions and nothing else, only
system DLLs imported (no MinGW runtime, no MSVC runtime), stripped, their debug info
in target/fmu/<Model>.dll.debug."""

import re
import subprocess
import zipfile

import pefile
import pytest

from fmu_support import built_fmu, target_dir

# The common and Co-Simulation functions of FMI 2.0 (FMI 2.0.4, sections 2.1 and 4.2).
FMI2_CS_FUNCTIONS = set("""
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset
fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize
fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative
fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus
fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus
""".split())

GLIBC_FLOOR = (2, 17)
MODELS = ["PendubotADRC", "PendubotPlant", "PendubotPushes"]


def run(*cmd: str) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


@pytest.fixture(scope="module", params=MODELS)
def library(request, tmp_path_factory):
    """(model identifier, path of binaries/linux64/<model>.so unpacked from the .fmu)."""
    name = request.param
    out = tmp_path_factory.mktemp(name)
    with zipfile.ZipFile(built_fmu(name)) as z:
        so = z.extract(f"binaries/linux64/{name}.so", out)
    return name, so


def test_there_are_34_functions():
    assert len(FMI2_CS_FUNCTIONS) == 34


def test_exactly_the_fmi2_functions_are_exported(library):
    _, so = library
    exported = {line.split()[-1] for line in run("nm", "-D", "--defined-only", so).splitlines()}
    assert exported == FMI2_CS_FUNCTIONS


def test_no_glibc_symbol_above_2_17_is_needed(library):
    _, so = library
    needed = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)", run("readelf", "-V", so))}
    assert needed, "readelf -V lists the GLIBC versions the library needs"
    too_new = sorted(v for v in needed if v > GLIBC_FLOOR)
    assert not too_new, f"needs GLIBC {['.'.join(map(str, v)) for v in too_new]}, above 2.17"


def sections(path) -> set:
    return set(re.findall(r"\]\s+(\.\S+)", run("readelf", "-S", "-W", str(path))))


def test_the_library_is_stripped_and_its_debug_info_is_beside_the_fmu(library):
    name, so = library
    inside = sections(so)
    assert not {s for s in inside if s.startswith(".debug")}, inside
    assert ".symtab" not in inside
    assert ".gnu_debuglink" in inside
    dumped = f"{so}.debuglink"
    run("objcopy", "--dump-section", f".gnu_debuglink={dumped}", so, f"{so}.copy")
    with open(dumped, "rb") as f:
        assert f.read().split(b"\0")[0].decode() == f"{name}.debug"
    debug = target_dir() / "fmu" / f"{name}.debug"
    assert debug.exists(), f"{debug}: the packager writes the debug info beside the .fmu"
    assert ".debug_info" in sections(debug) or ".debug_line" in sections(debug)


# What the win64 DLLs may import: DLLs of Windows itself (Windows 7 and later), and
# msvcrt.dll, the C runtime every Windows has had since 95 (not a redistributable MSVC
# runtime such as vcruntime140.dll or ucrtbase.dll of an app-local install).
WINDOWS_SYSTEM_DLLS = {"kernel32.dll", "advapi32.dll", "msvcrt.dll", "ntdll.dll", "userenv.dll",
                       "ws2_32.dll", "bcrypt.dll", "shell32.dll", "ole32.dll", "user32.dll",
                       "synchronization.dll"}


@pytest.fixture(scope="module", params=MODELS)
def dll(request, tmp_path_factory):
    """(model identifier, path of binaries/win64/<model>.dll unpacked from the .fmu)."""
    name = request.param
    out = tmp_path_factory.mktemp(f"{name}-win64")
    with zipfile.ZipFile(built_fmu(name)) as z:
        path = z.extract(f"binaries/win64/{name}.dll", out)
    return name, path


def test_the_win64_dll_is_an_x86_64_dll(dll):
    _, path = dll
    pe = pefile.PE(path, fast_load=True)
    assert pe.FILE_HEADER.Machine == pefile.MACHINE_TYPE["IMAGE_FILE_MACHINE_AMD64"]
    assert pe.is_dll()


def test_the_win64_dll_exports_exactly_the_fmi2_functions(dll):
    _, path = dll
    pe = pefile.PE(path)
    exported = {e.name.decode() for e in pe.DIRECTORY_ENTRY_EXPORT.symbols}
    assert exported == FMI2_CS_FUNCTIONS


def test_the_win64_dll_imports_only_system_dlls(dll):
    _, path = dll
    pe = pefile.PE(path)
    imported = {entry.dll.decode().lower() for entry in pe.DIRECTORY_ENTRY_IMPORT}
    assert imported, "the DLL imports kernel32 at least"
    assert imported <= WINDOWS_SYSTEM_DLLS, f"not system DLLs: {imported - WINDOWS_SYSTEM_DLLS}"


def section_names(pe: pefile.PE, data: bytes) -> list[str]:
    """The full names of the sections: a name longer than 8 bytes is "/N" in the
    section table, N the offset of the name in the COFF string table (which follows
    the symbol table, empty here)."""
    strings = pe.FILE_HEADER.PointerToSymbolTable + 18 * pe.FILE_HEADER.NumberOfSymbols
    names = []
    for section in pe.sections:
        name = section.Name.rstrip(b"\0")
        if name.startswith(b"/"):
            start = strings + int(name[1:])
            name = data[start:data.index(b"\0", start)]
        names.append(name.decode())
    return names


def test_the_win64_dll_is_stripped_and_its_debug_info_is_beside_the_fmu(dll):
    name, path = dll
    data = open(path, "rb").read()
    pe = pefile.PE(data=data, fast_load=True)
    assert pe.FILE_HEADER.NumberOfSymbols == 0, "no COFF symbol table"
    names = section_names(pe, data)
    assert not [s for s in names if s.startswith(".debug")], names
    assert ".gnu_debuglink" in names, names
    debuglink = pe.sections[names.index(".gnu_debuglink")]
    assert debuglink.get_data().split(b"\0")[0].decode() == f"{name}.dll.debug"
    debug = target_dir() / "fmu" / f"{name}.dll.debug"
    assert debug.exists(), f"{debug}: the packager writes the debug info beside the .fmu"
    debug_data = debug.read_bytes()
    debug_names = section_names(pefile.PE(data=debug_data, fast_load=True), debug_data)
    assert ".debug_info" in debug_names, debug_names
