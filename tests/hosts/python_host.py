"""What a user with nothing but fmpy and numpy does with the pythonfmu FMUs, in one process (run by the tests in a
bare virtual environment of each Python version; the project itself is not importable there).

    python python_host.py FMU_DIR OTHER_BUILD_DIR

Prints one JSON object:

* ``defaults``: ``fmpy.simulate_fmu(fmu)`` with no options, for every FMU (FMPy picks the step);
* ``pairs``: every ordered pair of the FMUs simulated one after the other (FMPy deletes each
  FMU's extraction folder after its run);
* ``builds``: the Plant of this build and of another build (with a changed default) alternately,
  through simulate_fmu and as two FMU2Slave instances stepped interleaved;
* ``loop``: a digest of the Plant's outputs over a 2 s BS2 closed loop stepped with FMU2Slave
  objects (Gauss-Seidel), and its last position;
* ``modules``: the bundles this process imported, each from its own FMU.
"""
import hashlib
import json
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

#: The FMUs to try, unless the third argument lists them (comma-separated): the test passes the registry's
FMUS = ("Plant", "Reference", "PI", "BS1", "BS2")


def attempt(function):
    try:
        return {"ok": True, "value": function()}
    except Exception as err:  # the host reports, the test decides
        return {"ok": False, "error": f"{type(err).__name__}: {err}"}


def last_y(fmu, **options):
    result = simulate_fmu(str(fmu), **options)
    name = "y" if "y" in result.dtype.names else result.dtype.names[1]
    return float(result[name][-1])


class Instance:
    def __init__(self, path, name):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.discrete = [v.name for v in md.modelVariables if v.causality == "output" and v.variability == "discrete"]
        self.inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def get(self):
        return dict(zip(self.outputs, self.slave.getReal([self.vr[n] for n in self.outputs])))

    def set(self, values):
        names = [n for n in self.inputs if n in values]
        if names:
            self.slave.setReal([self.vr[n] for n in names], [values[n] for n in names])


def interleaved(first, second):
    a, b = Instance(first, "a"), Instance(second, "b")
    for k in range(200):
        for instance in (a, b):
            instance.set({"i_v": 1e-3})
            instance.slave.doStep(k * 1e-3, 1e-3)
    return [a.get()["y"], b.get()["y"]]


def loop(fmu_dir):
    """Gauss-Seidel as the project's master does it: the inputs of a step are the outputs at its start, but for
    the discrete outputs (the held commands) of the FMUs stepped before in this step."""
    parts = [Instance(Path(fmu_dir) / f"{n}.fmu", n) for n in ("Reference", "BS2", "Plant")]
    row = {}
    for p in parts:
        row.update(p.get())
    digest = hashlib.sha256()
    times = np.arange(2001) * 1e6 / 1e9  # the master's grid of whole nanoseconds
    for k in range(2000):
        now, after = dict(row), {}
        for p in parts:
            p.set(now)
            p.slave.doStep(times[k], times[k + 1] - times[k])
            outputs = p.get()
            after.update(outputs)
            now.update({n: outputs[n] for n in p.discrete})
        row = after
        digest.update(np.array([row[n] for n in sorted(parts[-1].outputs)]).tobytes())  # the Plant's
    return {"digest": digest.hexdigest(), "y": row["y"]}


def main(fmu_dir, other_dir, names=FMUS):
    fmu_dir, other_dir = Path(fmu_dir), Path(other_dir)
    out = {"python": sys.version.split()[0]}
    out["defaults"] = {n: attempt(lambda n=n: last_y(fmu_dir / f"{n}.fmu")) for n in names}
    out["pairs"] = {}
    for a in names:
        for b in names:
            if a != b:
                out["pairs"][f"{a}->{b}"] = attempt(lambda a=a, b=b: [last_y(fmu_dir / f"{a}.fmu"),
                                                                      last_y(fmu_dir / f"{b}.fmu")])
    moving = {"start_values": {"i_v": 1e-3}, "stop_time": 0.2}  # a current, so that the mass matters
    out["builds"] = {
        "simulate_fmu": attempt(lambda: [last_y(fmu_dir / "Plant.fmu", **moving),
                                         last_y(other_dir / "Plant.fmu", **moving),
                                         last_y(fmu_dir / "Plant.fmu", **moving)]),
        "fmu2slave": attempt(lambda: interleaved(fmu_dir / "Plant.fmu", other_dir / "Plant.fmu")),
    }
    out["loop"] = attempt(lambda: loop(fmu_dir))
    out["modules"] = sorted({(m.split(".")[0], str(Path(getattr(sys.modules[m], "__file__", "") or "").parent.parent))
                             for m in list(sys.modules) if m.startswith("hydroservo_")})
    out["project_importable"] = any(m == "hydroservo" or m.startswith("hydroservo.") for m in sys.modules)
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], tuple(sys.argv[3].split(",")) if len(sys.argv) > 3 else FMUS)
