"""The compliance checks that read an FMU without running it (:mod:`orchestrator.compliance.package`): its
archive (unsafe paths, a library per platform folder, binaries or sources, the binary the other checks can run)
and its model description (the FMI version, the schema, fmpy's validation, units, the default experiment, output
dependencies), FMI 2.0 and 3.0, on native FMUs made here and on archives repacked or edited from them; each
finding's message and section of the standard."""
import zipfile
from dataclasses import replace
from types import SimpleNamespace

import pytest

from cfmu import CModel, Var, build, with_description
from orchestrator.compliance.package import (FATAL_PACKAGE, _topic_of, check_model_description, check_package,
                                             runnable_binary)

PASS_THROUGH = CModel("Static", [Var("u", causality="input", start=0.0, unit="m"),
                                 Var("y", causality="output", unit="m")],
                      outputs="V(y) = V(u);", dependencies={"y": ["u"]}, units={"m": {"m": 1}})
SECTION = {2: {"distribution": "FMI 2.0, 2.3", "binaries": "FMI 2.0, 2.3", "units": "FMI 2.0, 2.2.2",
               "experiment": "FMI 2.0, 2.2.5", "structure": "FMI 2.0, 2.2.8"},
           3: {"distribution": "FMI 3.0, 2.5", "binaries": "FMI 3.0, 2.5.1.4", "units": "FMI 3.0, 2.4.3",
               "experiment": "FMI 3.0, 2.4.6", "structure": "FMI 3.0, 2.4.8"}}
OWN_BINARY = {2: "binaries/linux64/Static.so", 3: "binaries/x86_64-linux/Static.so"}


def model(version: int, **changes) -> CModel:
    """PASS_THROUGH with ``changes``, as an FMU of FMI ``version`` (its Reals Float64 in 3.0)."""
    built = replace(PASS_THROUGH, fmi_version=version, **changes)
    if version == 3:
        built.variables = [replace(v, type="Float64") if v.type == "Real" else v for v in built.variables]
    return built


@pytest.fixture(scope="module")
def sound_fmus(tmp_path_factory):
    """FMI version -> a sound FMU of it."""
    return {version: build(model(version), tmp_path_factory.mktemp(f"fmi{version}")) for version in (2, 3)}


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def sound(request, sound_fmus):
    """(FMI version, a sound FMU of it)."""
    return request.param, sound_fmus[request.param]


def repacked(fmu, into, drop=(), add=None):
    """A copy of ``fmu`` without the members ``drop`` and with ``add`` (name -> text)."""
    copy = into / fmu.name
    with zipfile.ZipFile(fmu) as original, zipfile.ZipFile(copy, "w") as z:
        for member in original.namelist():
            if member not in drop:
                z.writestr(member, original.read(member))
        for name, text in (add or {}).items():
            z.writestr(name, text)
    return copy


def package_findings(path):
    findings, _ = check_package(path)
    return [(f.severity, f.message, f.section) for f in findings]


def description_findings(path):
    _, md = check_package(path)
    return [(f.severity, f.message, f.section) for f in check_model_description(path, md) if f.severity != "info"]


# -- the archive ---------------------------------------------------------------------------------------------

def test_a_sound_archive_and_description_have_no_finding(sound):
    version, fmu = sound
    findings, md = check_package(fmu)
    assert findings == [] and md.modelName == "Static"
    assert check_model_description(fmu, md) == []


@pytest.mark.parametrize("name", ["/absolute.txt", "../up.txt", "resources/../../up.txt", "resources\\windows.txt",
                                  "C:/drive.txt", "a folder:stream/file.txt"])
def test_an_unsafe_path_is_an_error_naming_it(sound, tmp_path, name):
    version, fmu = sound
    assert package_findings(repacked(fmu, tmp_path, add={name: "x"})) == [
        ("error", f"unsafe path in the archive: '{name}' (absolute, with '..' or a backslash)",
         SECTION[version]["distribution"])]


@pytest.mark.parametrize("name", ["resources/a..b.txt", "resources/at 10:30.txt", "documentation/index.html"])
def test_a_path_that_only_looks_unsafe_is_none(sound, tmp_path, name):
    assert package_findings(repacked(sound[1], tmp_path, add={name: "x"})) == []


@pytest.mark.parametrize("version, folder, library", [
    (2, "win64", "Static.dll"), (2, "win32", "Static.dll"), (2, "darwin64", "Static.dylib"),
    (2, "linux32", "Static.so"),
    (3, "x86_64-windows", "Static.dll"), (3, "aarch64-darwin", "Static.dylib"), (3, "aarch64-linux", "Static.so"),
])
def test_a_platform_folder_without_the_library_is_an_error(sound_fmus, tmp_path, version, folder, library):
    assert package_findings(repacked(sound_fmus[version], tmp_path, add={f"binaries/{folder}/readme.txt": "x"})) == [
        ("error", f"binaries/{folder}/ has no {library}", SECTION[version]["binaries"])]


@pytest.mark.parametrize("version, folder, found, severity, said", [
    # where file names ignore case the library loads (OSP's cpp-fmus ship binaries/win32/chassis.dll for Chassis)
    (2, "win32", "static.dll", "warning", "has static.dll, not Static.dll: it loads only where file names ignore case "
                                          "(Windows)"),
    (3, "aarch64-darwin", "STATIC.dylib", "warning",
     "has STATIC.dylib, not Static.dylib: it loads only where file names ignore case (macOS by default)"),
    (2, "linux32", "static.so", "error", "has no Static.so (it has static.so: file names there tell case apart)"),
])
def test_a_library_named_in_another_case_is_a_warning_where_case_is_ignored(sound_fmus, tmp_path, version, folder,
                                                                             found, severity, said):
    assert package_findings(repacked(sound_fmus[version], tmp_path, add={f"binaries/{folder}/{found}": "x"})) == [
        (severity, f"binaries/{folder}/ {said}", SECTION[version]["binaries"])]


@pytest.mark.parametrize("model_exchange_binary", [True, False], ids=["both", "model exchange's missing"])
def test_each_interfaces_library_is_looked_for(sound, tmp_path, model_exchange_binary):
    # an FMU of both interfaces with two identifiers needs both libraries in each platform folder
    version, fmu = sound
    with zipfile.ZipFile(fmu) as z:
        description = z.read("modelDescription.xml").decode()
    both = description.replace("<CoSimulation", '<ModelExchange modelIdentifier="StaticME"/><CoSimulation', 1)
    assert both.count("<ModelExchange") == 1
    folder = OWN_BINARY[version].rsplit("/", 1)[0]
    added = {"modelDescription.xml": both, **({f"{folder}/StaticME.so": "x"} if model_exchange_binary else {})}
    findings = package_findings(repacked(fmu, tmp_path, drop={"modelDescription.xml"}, add=added))
    assert findings == ([] if model_exchange_binary else
                        [("error", f"{folder}/ has no StaticME.so", SECTION[version]["binaries"])])


@pytest.mark.parametrize("version, folder", [(2, "x86_64-linux"), (2, "riscv64"), (3, "win64"), (3, "linux"),
                                             (3, "x86_64-plan9")])
def test_a_folder_that_names_no_platform_of_the_version_is_left_alone(sound_fmus, tmp_path, version, folder):
    assert package_findings(repacked(sound_fmus[version], tmp_path, add={f"binaries/{folder}/readme.txt": "x"})) == []


def test_the_own_platforms_library_missing_is_an_error(sound, tmp_path):
    version, fmu = sound
    folder = OWN_BINARY[version].rsplit("/", 1)[0]
    assert package_findings(repacked(fmu, tmp_path, drop={OWN_BINARY[version]}, add={f"{folder}/readme.txt": "x"})) == [
        ("error", f"{folder}/ has no Static.so", SECTION[version]["binaries"])]


@pytest.mark.parametrize("added", [{}, {"binaries/readme.txt": "a file in binaries/ is no platform folder"},
                                   {"binaries//readme.txt": "nor is a folder without a name"}])
def test_neither_binaries_nor_sources_is_an_error(sound, tmp_path, added):
    version, fmu = sound
    assert package_findings(repacked(fmu, tmp_path, drop={OWN_BINARY[version]}, add=added)) == [
        ("error", "neither binaries/ nor sources/: the FMU cannot be run anywhere", SECTION[version]["binaries"])]


def test_sources_alone_are_no_error(sound, tmp_path):
    version, fmu = sound
    assert package_findings(repacked(fmu, tmp_path, drop={OWN_BINARY[version]}, add={"sources/Static.c": ""})) == []


def test_what_is_no_fmu_archive_is_one_finding_and_no_description(sound, tmp_path):
    version, fmu = sound
    not_zip = tmp_path / "text.fmu"
    not_zip.write_text("not a zip archive")
    no_description = repacked(fmu, tmp_path, drop={"modelDescription.xml"})
    (tmp_path / "cut").mkdir()
    unreadable = repacked(fmu, tmp_path / "cut", drop={"modelDescription.xml"},
                          add={"modelDescription.xml": "<fmiModelDescription"})
    for path, reason, section in [
            (not_zip, "not a zip archive (", "FMI 2.0, 2.3; FMI 3.0, 2.5"),
            (no_description, "no modelDescription.xml at the root", "FMI 2.0, 2.3; FMI 3.0, 2.5.1"),
            (unreadable, "the model description cannot be read (", "FMI 2.0, 2.2; FMI 3.0, 2.4")]:
        findings, md = check_package(path)
        assert md is None and len(findings) == 1 and findings[0].severity == "error"
        assert findings[0].message.startswith(f"{FATAL_PACKAGE}: {reason}"), findings[0].message
        assert findings[0].section == section


# -- the model description -----------------------------------------------------------------------------------

def test_real_variables_without_a_unit_are_named_the_first_five(sound, tmp_path):
    version, _ = sound
    names = "abcdef"
    many = model(version, variables=[Var(n, causality="parameter", start=1.0) for n in names]
                 + [Var("y", causality="output", unit="m")], outputs="V(y) = V(a);", dependencies={"y": []})
    assert description_findings(build(many, tmp_path)) == [
        ("warning", "6 real variable(s) without a unit: 'a', 'b', 'c', 'd', 'e' and 1 more", SECTION[version]["units"])]


def test_five_without_a_unit_are_all_named(sound, tmp_path):
    version, _ = sound
    five = model(version, variables=[Var(n, causality="parameter", start=1.0) for n in "abcd"]
                 + [Var("y", causality="output")], outputs="V(y) = V(a);", dependencies={"y": []}, units={})
    assert description_findings(build(five, tmp_path)) == [
        ("warning", "5 real variable(s) without a unit: 'a', 'b', 'c', 'd', 'y'", SECTION[version]["units"])]


def test_a_unit_of_the_declared_type_is_a_unit(sound, tmp_path):
    # (and FMI 3.0's independent variable, time, needs none: the FMUs of tests/cfmu3.py give it none)
    version, _ = sound
    typed = model(version, variables=[Var("u", causality="input", start=0.0, declared_type="Length"),
                                      Var("y", causality="output", unit="m")], types={"Length": {"unit": "m"}})
    assert description_findings(build(typed, tmp_path)) == []


@pytest.mark.parametrize("stop, step, expected", [
    (None, None, ("warning", "no DefaultExperiment: importers must be told start, stop and step")),
    (1.0, None, ("info", "the DefaultExperiment gives no stepSize: the checks step at 0.01 s")),
])
def test_a_default_experiment_missing_or_without_a_step(sound, tmp_path, stop, step, expected):
    version, _ = sound
    fmu = build(model(version, stop_time=stop, step_size=step), tmp_path)
    _, md = check_package(fmu)
    assert [(f.severity, f.message, f.section) for f in check_model_description(fmu, md)] == [
        (*expected, SECTION[version]["experiment"])]


def test_outputs_without_dependencies_beside_inputs_are_named_the_first_five(sound, tmp_path):
    version, _ = sound
    outputs = [Var(f"y{i}", causality="output", unit="m") for i in range(1, 7)]
    undeclared = model(version, variables=[PASS_THROUGH.variables[0], *outputs],
                       outputs=" ".join(f"V(y{i}) = V(u);" for i in range(1, 7)), dependencies=None)
    assert description_findings(build(undeclared, tmp_path)) == [
        ("warning", "output(s) 'y1', 'y2', 'y3', 'y4', 'y5' and 1 more declare no dependencies: an importer must take "
                    "each to depend on every input, which makes false algebraic loops", SECTION[version]["structure"])]


def test_outputs_without_dependencies_and_no_inputs_are_no_finding(sound, tmp_path):
    version, _ = sound
    alone = model(version, variables=[Var("k", causality="parameter", start=1.0, unit="m"),
                                      Var("y", causality="output", unit="m")], outputs="V(y) = V(k);",
                  dependencies=None)
    assert description_findings(build(alone, tmp_path)) == []


def test_only_fmi_2_and_3_are_checked(sound):
    findings = check_model_description(sound[1], SimpleNamespace(fmiVersion="1.0"))
    assert [(f.severity, f.message, f.section) for f in findings] == [
        ("error", "FMI 1.0: only FMI 2.0 and 3.0 FMUs are checked", "")]


def test_outputs_without_dependencies_five_are_all_named(sound, tmp_path):
    version, _ = sound
    outputs = [Var(f"y{i}", causality="output", unit="m") for i in range(1, 6)]
    undeclared = model(version, variables=[PASS_THROUGH.variables[0], *outputs],
                       outputs=" ".join(f"V(y{i}) = V(u);" for i in range(1, 6)), dependencies=None)
    assert [message.split(" declare")[0] for _, message, _ in description_findings(build(undeclared, tmp_path))] == [
        "output(s) 'y1', 'y2', 'y3', 'y4', 'y5'"]


def test_a_declared_type_without_a_unit_gives_none(sound, tmp_path):
    version, _ = sound
    typed = model(version, variables=[Var("u", causality="input", start=0.0, declared_type="Length"),
                                      Var("y", causality="output", declared_type="Length")],
                  types={"Length": {"unit": "m"}})
    fmu = with_description(build(typed, tmp_path), lambda text: text.replace('name="Length" unit="m"', 'name="Length"')
                           .replace('<Real unit="m"', '<Real'), tmp_path / "no_unit.fmu")
    assert description_findings(fmu) == [
        ("warning", "2 real variable(s) without a unit: 'u', 'y'", SECTION[version]["units"])]


def test_a_float32_without_a_unit_counts_in_fmi3(tmp_path):
    single = model(3, variables=[Var("u", "Float32", causality="input", start=0.0),
                                 Var("y", causality="output", unit="m")], outputs="V(y) = V(u);")
    assert description_findings(build(single, tmp_path)) == [
        ("warning", "1 real variable(s) without a unit: 'u'", SECTION[3]["units"])]


# -- the schema and fmpy's validation (FMI 2.0: the same code serves 3.0) --------------------------------------------

def edited(fmu, tmp_path, edit, name="edited"):
    return with_description(fmu, edit, tmp_path / f"{name}.fmu")


def test_a_description_against_the_schema_is_read_and_its_first_five_problems_named(sound_fmus, tmp_path):
    def seven_unknown_attributes(text):
        for tag in ("<CoSimulation ", "<UnitDefinitions", "<Unit ", "<DefaultExperiment ", "<ModelVariables",
                    "<ModelStructure", "<InitialUnknowns"):
            text = text.replace(tag, tag.rstrip() + ' bogus="1" ', 1)
        return text
    fmu = edited(sound_fmus[2], tmp_path, seven_unknown_attributes)
    findings, md = check_package(fmu)
    assert findings == [] and md is not None   # read without the schema: the schema is a finding of its own
    assert description_findings(fmu) == [
        ("error", f"modelDescription.xml, line 2: not valid FMI 2.0 (Element '{element}', attribute 'bogus': The "
                  f"attribute 'bogus' is not allowed.)", "FMI 2.0, 2.2")
        for element in ("CoSimulation", "UnitDefinitions", "Unit", "DefaultExperiment", "ModelVariables")]


@pytest.mark.parametrize("edit, finding", [
    (lambda text: text.replace('name="y"', 'name="u"'),
     ("error", 'The variable name "u" (line 2) is not unique.', "FMI 2.0, 2.2.7")),
    (lambda text: text.replace('<Outputs><Unknown index="2" dependencies="1" />', '<Outputs><Unknown index="1" />'),
     ("error", 'ModelStructure/Outputs must have exactly one entry for each variable with causality="output".',
      "FMI 2.0, 2.2.8")),
])
def test_what_fmpys_validation_finds_past_the_schema_is_an_error_of_its_section(sound_fmus, tmp_path, edit, finding):
    assert description_findings(edited(sound_fmus[2], tmp_path, edit))[0] == finding


@pytest.mark.parametrize("problem, topic", [
    ("ModelStructure/Outputs must list every output", "structure"),
    ("the ModelStructure is empty", "structure"),
    ("the InitialUnknowns are not sorted", "structure"),
    ("Outputs: index 3 is no output", "structure"),
    ('The variable name "u" (line 2) is not unique.', "variables"),
    ("a Variable without a type", "variables"),
    ('"x" has no start value', "variables"),
    ("the modelIdentifier is not a C name", "description"),
])
def test_fmpys_problems_are_sorted_by_the_section_they_concern(problem, topic):
    assert _topic_of(problem) == topic


def test_a_description_without_co_simulation_is_checked_as_far_as_it_goes(sound_fmus, tmp_path):
    fmu = edited(sound_fmus[2], tmp_path, lambda text: text.replace("<CoSimulation ", "<ModelExchange "))
    _, md = check_package(fmu)
    assert ("info", "not a co-simulation FMU: only the archive and the model description are checked",
            "FMI 2.0, 2.2.1") in [(f.severity, f.message, f.section) for f in check_model_description(fmu, md)]
    assert not runnable_binary(fmu, md)


def test_the_binary_the_checks_can_run_is_this_platforms_co_simulation_library(sound, tmp_path):
    version, fmu = sound
    _, md = check_package(fmu)
    assert runnable_binary(fmu, md)
    assert not runnable_binary(repacked(fmu, tmp_path, drop={OWN_BINARY[version]}, add={"sources/Static.c": ""}), md)
