"""Controller FMUs from outside the project's build, as another tool would export them: the tests' foreign FMUs.

* :func:`c_fmu`: the hand-written PD of ``pd_model.h`` (``pd_fmi2.c``, ``pd_fmi3.c``) compiled with the
  machine's cc against FMPy's FMI headers, under a modelDescription written here; a *variant* changes its port
  names and units (one that needs a map, one with a wrong unit, one with a port the loop does not have) or
  injects a fault (an error status, a segmentation fault, a hang at t = ``t_fault``);
* :func:`python_fmu`: the pythonfmu PD of ``examples/pd_controller``, built by ``pythonfmu build``.

Nothing here uses the project's core, its model declarations or its FMU build.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
#: value reference, name, causality, variability, unit, start, min, max, description
PORTS = [
    (0, "T_s", "parameter", "fixed", "s", 1e-3, 1e-6, 1.0, "sample period"),
    (1, "K_p", "parameter", "tunable", "A/m", 0.1, 1e-3, 10.0, "proportional gain"),
    (2, "K_d", "parameter", "tunable", "A.s/m", 0.0005, 0.0, 0.1, "derivative gain"),
    (3, "i_max", "parameter", "fixed", "A", 0.005, 1e-6, 1.0, "current limit"),
    (4, "y_r", "input", "continuous", "m", 0.0, None, None, "reference position"),
    (5, "y_r_d1", "input", "continuous", "m/s", 0.0, None, None, "reference velocity"),
    (6, "y_m", "input", "continuous", "m", 0.0, None, None, "measured position"),
    (7, "v_m", "input", "continuous", "m/s", 0.0, None, None, "measured velocity"),
    (8, "i_v", "output", "discrete", "A", None, None, None, "valve current, held"),
    (9, "t_fault", "parameter", "fixed", "s", 0.5, 0.0, 1e9, "when the injected fault strikes"),
]
#: Variants: renames (vr -> (name, unit)), start values (vr -> value), extra inputs, the fault.
VARIANTS = {
    "standard": {},
    # the loop's names and units nowhere: positions in mm, the current in mA, the sample period Ts
    "mapped": {"rename": {0: ("Ts", "s"), 4: ("ref", "mm"), 5: ("ref_rate", "mm/s"), 6: ("pos", "mm"),
                          7: ("vel", "mm/s"), 8: ("cmd", "mA")}, "start": {3: 5.0}},
    "wrong_unit": {"rename": {6: ("y_m", "mm")}},
    "missing_port": {"extra": [(10, "F_load", "input", "continuous", "N", 0.0, None, None, "load force")]},
    "error": {"fault": 1},
    "segfault": {"fault": 2},
    "hang": {"fault": 3},
    "model_exchange": {"interface": "ModelExchange"},  # the same model offered for Model Exchange only
}
#: The map that wires the "mapped" variant: the loop's value per unit of the FMU's.
MAPPED_MAP = """\
Ts = "T_s"
ref = {name = "y_r", scale = 0.001}
ref_rate = {name = "y_r_d1", scale = 0.001}
pos = {name = "y_m", scale = 0.001}
vel = {name = "v_m", scale = 0.001}
cmd = {name = "i_v", scale = 0.001}
"""


def headers() -> Path:
    """FMPy's copy of the FMI headers.

    Returns
    -------
    pathlib.Path
    """
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def _variables(version: int, variant: dict) -> tuple[str, str]:
    rename, start = variant.get("rename", {}), variant.get("start", {})
    real, outputs = [], []
    index = 0
    rows = [*PORTS, *variant.get("extra", [])]
    for vr, name, causality, variability, unit, value, low, high, text in rows:
        name, unit = rename.get(vr, (name, unit))
        value = start.get(vr, value)
        attributes = f'name="{name}" valueReference="{vr}" causality="{causality}" variability="{variability}" ' \
                     f'description="{text}"'
        if causality == "parameter":
            attributes += ' initial="exact"' if version == 2 else ""
        detail = f'unit="{unit}"' + (f' min="{low!r}"' if low is not None else "") + \
                 (f' max="{high!r}"' if high is not None else "")
        if value is not None:
            detail += f' start="{value!r}"'
        if version == 2:
            real.append(f'    <ScalarVariable {attributes}><Real {detail}/></ScalarVariable>')
        else:
            real.append(f'    <Float64 {attributes} {detail}/>')
        index += 1
        if causality == "output":
            outputs.append(index if version == 2 else vr)
    fault = variant.get("fault", 0)
    if version == 2:
        real.append(f'    <ScalarVariable name="fault" valueReference="100" causality="parameter" variability="fixed" '
                    f'initial="exact" description="injected fault"><Integer start="{fault}" min="0" max="3"/>'
                    '</ScalarVariable>')
        structure = "".join(f'<Unknown index="{k}"/>' for k in outputs)
        return "\n".join(real), f"<Outputs>{structure}</Outputs>"
    real.append(f'    <Int32 name="fault" valueReference="100" causality="parameter" variability="fixed" '
                f'start="{fault}" min="0" max="3" description="injected fault"/>')
    return "\n".join(real), "".join(f'<Output valueReference="{vr}"/>' for vr in outputs)


#: The units the variants use, with their base units (what a tool's export declares).
UNITS = {"s": 's="1"', "A/m": 'm="-1" A="1"', "A.s/m": 'm="-1" s="1" A="1"', "A": 'A="1"', "m": 'm="1"',
         "m/s": 'm="1" s="-1"', "mm": 'm="1" factor="0.001"', "mm/s": 'm="1" s="-1" factor="0.001"',
         "mA": 'A="1" factor="0.001"', "N": 'kg="1" m="1" s="-2"'}


def _units() -> str:
    return "  <UnitDefinitions>\n" + "\n".join(f'    <Unit name="{name}"><BaseUnit {base}/></Unit>'
                                               for name, base in UNITS.items()) + "\n  </UnitDefinitions>"


def _model_description(version: int, model: str, variant: dict) -> str:
    text = _co_simulation_description(version, model, variant)
    if variant.get("interface") == "ModelExchange":
        start = text.index("<CoSimulation")
        end = text.index("/>", start) + 2
        text = text[:start] + f'<ModelExchange modelIdentifier="{model}"/>' + text[end:]
    return text


def _co_simulation_description(version: int, model: str, variant: dict) -> str:
    variables, structure = _variables(version, variant)
    if version == 3:
        variables = '    <Float64 name="time" valueReference="999" causality="independent" variability="continuous" ' \
                    'description="time"/>\n' + variables
    token = f'guid="{{{uuid.uuid4()}}}"' if version == 2 else f'instantiationToken="{{{uuid.uuid4()}}}"'
    internal = "" if version == 2 else ' fixedInternalStepSize="0.001"'
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}.0" modelName="{model}" {token}
  description="a hand-written PD controller" generationTool="a hand-written test model" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{model}" canHandleVariableCommunicationStepSize="true"{internal}/>
{_units()}
  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.001"/>
  <ModelVariables>
{variables}
  </ModelVariables>
  <ModelStructure>{structure}</ModelStructure>
</fmiModelDescription>
"""


def c_fmu(folder: Path, version: int = 2, variant: str = "standard", model: str | None = None) -> Path:
    """The hand-written PD as an FMI ``version`` co-simulation FMU of ``variant`` (:data:`VARIANTS`), in ``folder``.

    Returns
    -------
    pathlib.Path
        The .fmu file.
    """
    folder = Path(folder)
    model = model or f"PD{version}_{variant}"
    work = folder / f"{model}.build"
    shutil.rmtree(work, ignore_errors=True)
    platform = "linux64" if version == 2 else "x86_64-linux"
    binaries = work / "binaries" / platform
    binaries.mkdir(parents=True)
    source = HERE / f"pd_fmi{version}.c"
    refusals = ["-DFMI3"] if version == 3 else []
    # the binary's start values are the modelDescription's, as any tool's export compiles them
    starts = [f"-DPD_FAULT={VARIANTS[variant].get('fault', 0)}"] + \
        [f"-DPD_I_MAX={VARIANTS[variant]['start'][3]!r}"] if 3 in VARIANTS[variant].get("start", {}) else \
        [f"-DPD_FAULT={VARIANTS[variant].get('fault', 0)}"]
    subprocess.run(["cc", "-shared", "-fPIC", "-O2", f"-I{headers()}", f"-I{HERE}", str(source), *refusals, *starts,
                    str(HERE / "unsupported.c"), "-o", str(binaries / f"{model}.so"), "-lm"], check=True,
                   capture_output=True)
    (work / "modelDescription.xml").write_text(_model_description(version, model, VARIANTS[variant]))
    path = folder / f"{model}.fmu"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(work.rglob("*")):
            if f.is_file():
                zf.write(f, f.relative_to(work).as_posix())
    shutil.rmtree(work)
    return path


def python_fmu(folder: Path) -> Path:
    """The pythonfmu PD of ``examples/pd_controller`` as the README builds it.

    Returns
    -------
    pathlib.Path
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pythonfmu = Path(sys.executable).parent / "pythonfmu"
    subprocess.run([str(pythonfmu), "build", "-f", str(ROOT / "examples" / "pd_controller" / "pd.py"), "--dest",
                    str(folder)], check=True, capture_output=True)
    return folder / "PD.fmu"


def without_binary(source: Path, folder: Path) -> Path:
    """A copy of the FMU ``source`` whose only binary is for another platform (win64, x86_64-windows).

    Returns
    -------
    pathlib.Path
    """
    path = Path(folder) / f"{source.stem}_windows.fmu"
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            name = item.filename.replace("linux64", "win64").replace("x86_64-linux", "x86_64-windows")
            if name.endswith(".so"):
                name = name[:-3] + ".dll"
            dst.writestr(name, src.read(item))
    return path
