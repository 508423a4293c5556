"""What a user with nothing but fmpy and numpy does with the FMI 3 set and the Model Exchange Plant (run by the
tests in a bare virtual environment; the project itself is not importable there).

    python python_host_fmi3.py FMI3_DIR FMI2_NATIVE_DIR INPUT_CSV

Prints one JSON object: ``fmi3``, the last value of each FMI 3 FMU's first output under ``simulate_fmu`` with
no options (the Plant's ``y``); ``me``, the largest |y| of the Plant as Model Exchange under CVode with the
input file, for the FMI 2 and the FMI 3 FMU; ``project_importable``.
"""
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

fmi3, native, inputs = (Path(a) for a in sys.argv[1:4])
out = {"fmi3": {}, "me": {}, "project_importable": importlib.util.find_spec("hydroservo") is not None}
for fmu in sorted(fmi3.glob("*.fmu")):
    result = simulate_fmu(str(fmu))
    name = "y" if "y" in result.dtype.names else result.dtype.names[1]
    out["fmi3"][fmu.stem] = float(result[name][-1])
table = np.genfromtxt(inputs, delimiter=",", names=True)
signals = np.array([tuple(row) for row in table], dtype=[("time", float), ("i_v", float), ("F_ext", float)])
for key, folder in (("fmi2", native), ("fmi3", fmi3)):
    result = simulate_fmu(str(folder / "Plant.fmu"), fmi_type="ModelExchange", stop_time=2.4, input=signals,
                          output=["y"], relative_tolerance=1e-8)
    out["me"][key] = float(np.max(np.abs(result["y"])))
print(json.dumps(out))
