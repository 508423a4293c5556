"""The generated laws as the tests use them: the Python rendering of the C statements, and the true model."""
from __future__ import annotations

import functools

import importlib

from hydroservo import codegen
from hydroservo.core import Instance
from fmus.plant import default_plant_parameters


@functools.cache
def law(name: str) -> codegen.Law:
    """The law ``name`` (bs1_law, bs2_law, bs2of_law) from its controller's derivation."""
    return importlib.import_module(f"fmus.controller.{name.removesuffix('_law')}.derivation").law()


@functools.cache
def source(name: str) -> str:
    """The Python rendering of the generated law ``name`` (bs1_law, bs2_law, bs2of_law)."""
    return codegen.python_source(law(name))


def load(text: str, name: str):
    """(constants, law, extra functions...) of a rendering."""
    namespace = {}
    exec(compile(text, f"<{name}>", "exec"), namespace)
    functions = [namespace[f"{name}_constants"], namespace[name]]
    functions += [namespace[f] for f in sorted(namespace) if f.startswith(f"{name}_") and f != f"{name}_constants"]
    return tuple(functions)


def current(model: str, **kwargs) -> Instance:
    """An instance of ``model`` as its sources are now (not as the installed package's library was built)."""
    import fmus
    from hydroservo.ondemand import library_for
    return Instance(model, lib=library_for(fmus.spec(model)), **kwargs)


def design_parameters(controller: str) -> tuple[list[float], float]:
    """(theta, b) of the design model with Table 1's values, as the controller's core computes them.

    theta_hat and lambda_hat = 1/b are a controller's outputs at initialisation, for its model parameters;
    BS2's b is for its scaled spool coordinate.
    """
    t1 = default_plant_parameters()
    c = current(controller)
    model = {v.name: t1[v.name] for v in c.info.of("parameter") if v.description.startswith("controller model")}
    c.start(parameters=model)
    n = 4 if controller == "BS1" else 6
    theta = [c.get(f"theta_hat{j}") for j in range(1, n + 1)]
    return theta, 1.0 / c.get("lambda_hat")


def compiled_and_rendered_agree(name: str, cases: int = 100, seed: int = 5) -> None:
    """The core's compiled law ``name`` (and its extra functions) and its Python rendering return the same
    floats, bit for bit, at random gains and inputs."""
    import random

    from hydroservo.core import Law
    from hydroservo.ondemand import library_for
    functions = load(source(name), name)
    constants_fn, rendered = functions[0], functions[1:]
    lib = library_for(law(name).model)  # the law as its sources are now
    compiled = [Law(name, lib)] + [Law(f"{name}_{key}", lib) for key in sorted(law(name).extra)]
    rng = random.Random(seed)
    for _ in range(cases):
        gains = [rng.uniform(0.1, 400.0) for _ in compiled[0].gains]
        c_python = constants_fn(*gains)
        c_core = compiled[0].constants(*gains)
        assert list(c_core) == list(c_python)
        inputs = [rng.uniform(-2.0, 2.0) for _ in compiled[0].inputs]
        for core_function, python_function in zip(compiled, rendered):
            assert list(core_function.evaluate(inputs, c_core)) == list(python_function(*inputs, *c_python))
