"""Write the models' generated C: the Plant's equations, every registered controller's law, and each model's
variable header.

    python -m fmus.generate                 # regenerate what differs
    python -m fmus.generate --only BS2OF    # one model (its name, or its controller's)
    python -m fmus.generate --check         # exit 1 if a committed file differs from its regeneration

Each generated file lies in its model's folder (``fmus/plant/plant_equations.[ch]``,
``fmus/controller/<name>/<law>.[ch]``), written by :mod:`hydroservo.codegen` from the
symbolic model or the derivation; everything takes about 11 s (BS2OF's derivation 6 s, with
sympy's ``free_symbols`` memoized: :func:`hydroservo.codegen.memoized_free_symbols`), and
``--only`` takes one model.  Each model's ``<name>_vars.h`` (its variables' index constants and
value references, :mod:`hydroservo.tables`) is written beside its C file too, for reading: the
builds write their own from the declaration.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hydroservo import codegen, tables

from .controller import CONTROLLERS
from .plant import PLANT
from .plant import generate as plant_generate
from .reference import REFERENCE


def targets(only: str | None = None) -> dict[Path, object]:
    """The generated files: path -> function returning its text (of one model if ``only`` names it).

    Returns
    -------
    dict

    Raises
    ------
    KeyError
        ``only`` names no model that has generated files.
    """
    owners = {PLANT.name.lower(): lambda: {**plant_generate.files(), **_variables(PLANT)},
              REFERENCE.name.lower(): lambda: _variables(REFERENCE)}
    for c in CONTROLLERS.values():
        owners[c.fmu.lower()] = owners[c.name.lower()] = (lambda c=c: {**(_law_files(c) if c.derivation else {}),
                                                                      **_variables(c.spec)})
    if only is not None:
        if only.lower() not in owners:
            raise KeyError(f"--only {only}: no model is called so (the models: "
                           f"{', '.join([PLANT.name, REFERENCE.name, *(c.fmu for c in CONTROLLERS.values())])})")
        return dict(owners[only.lower()]())
    out = {}
    for files in dict.fromkeys(owners.values()):
        out.update(files())
    return out


def law_stem(controller) -> str:
    """The file stem of a controller's generated law, ``<name>_law`` beside its C file.

    Returns
    -------
    str
    """
    return f"{controller.name}_law"


def variables_header(spec) -> Path:
    """Where a model's variable header is kept beside its C file (``fmus/controller/pi/pi_vars.h``).

    Returns
    -------
    pathlib.Path
    """
    return spec.sources[0].parent / f"{spec.stem}.h"


def _variables(spec) -> dict:
    return {variables_header(spec): lambda: tables.variables_c(spec)[0]}


def _law_files(controller) -> dict:
    def text(part):
        def make():
            law = controller.law()
            if law.name != law_stem(controller):
                raise ValueError(f"{controller.name}: its law is named {law.name}, not {law_stem(controller)}")
            return codegen.law_c(law)[part]
        return make
    stem = controller.folder / law_stem(controller)
    return {stem.with_suffix(".h"): text(0), stem.with_suffix(".c"): text(1)}


def main(argv=None) -> int:
    """Write (or with ``--check`` compare) the generated files.

    Returns
    -------
    int
        The exit status: 1 if a file differs from its regeneration, 2 for a bad command line.
    """
    parser = argparse.ArgumentParser(description="Write the models' generated C from their symbolic models.")
    parser.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    parser.add_argument("--only", metavar="NAME", help="one model: Plant, or a controller's FMU or name")
    args = parser.parse_args(argv)
    try:
        files = targets(args.only)
    except KeyError as err:
        print(f"error: {err.args[0]}", file=sys.stderr)
        return 2
    status = 0
    for path, make in files.items():
        text = make()
        if args.check:
            if not path.exists() or path.read_text() != text:
                print(f"{path} differs from its regeneration")
                status = 1
        elif not path.exists() or path.read_text() != text:
            path.write_text(text)
            print(f"wrote {path}")
    return status


if __name__ == "__main__":
    sys.exit(main())
