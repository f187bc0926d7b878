"""The shared libraries inside both packaged FMUs, as a user who unpacks the .fmu
sees them: they load on glibc 2.17 and later (manylinux2014), export the 34
functions of the FMI 2.0 Co-Simulation API and nothing else, and are stripped,
their debug info beside the .fmu (target/fmu/<Model>.debug)."""

import re
import subprocess
import zipfile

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
MODELS = ["PendubotADRC", "PendubotPlant"]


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
