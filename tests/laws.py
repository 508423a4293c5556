"""The generated laws as the tests use them: the Python rendering of the C statements, and the true model."""
from __future__ import annotations

import functools

from hydroservo import codegen
from hydroservo.core import Instance
from hydroservo.parameters import default_plant_parameters


@functools.cache
def source(name: str) -> str:
    """The Python rendering of the generated law ``name`` (bs1_law, bs2_law)."""
    return codegen.python_source(codegen.LAWS[name]())


def load(text: str, name: str):
    """(constants, law, extra functions...) of a rendering."""
    namespace = {}
    exec(compile(text, f"<{name}>", "exec"), namespace)
    functions = [namespace[f"{name}_constants"], namespace[name]]
    functions += [namespace[f] for f in sorted(namespace) if f.startswith(f"{name}_") and f != f"{name}_constants"]
    return tuple(functions)


def design_parameters(controller: str) -> tuple[list[float], float]:
    """(theta, b) of the design model with Table 1's values, as the controller's core computes them.

    theta_hat and lambda_hat = 1/b are a controller's outputs at initialisation, for its model parameters;
    BS2's b is for its scaled spool coordinate.
    """
    t1 = default_plant_parameters()
    c = Instance(controller)
    model = {v.name: t1[v.name] for v in c.info.of("parameter") if v.description.startswith("controller model")}
    c.start(parameters=model)
    n = 4 if controller == "BS1" else 6
    theta = [c.get(f"theta_hat{j}") for j in range(1, n + 1)]
    return theta, 1.0 / c.get("lambda_hat")
