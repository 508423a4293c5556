"""Parameter files: the values a tuning found, as ``[FMU]`` tables of ``name = value`` (TOML), that
``--params FILE`` applies to ``cosim run``, ``cosim compare`` and ``cosim robustness``.

    # cosim tune --controller bs2 ...: MPA 0.000119 -> 0.0000981
    [BS2]
    L1 = 212.5
    Gamma1 = 3.1e-05
"""
from __future__ import annotations

import math
from pathlib import Path


class ParameterFileError(ValueError):
    """A parameter file that cannot be read: the message names the file and the entry."""


def read_values(path: Path) -> dict:
    """The tables of a parameter file, FMU -> name -> value (numbers only; checked against the FMUs later).

    Returns
    -------
    dict

    Raises
    ------
    ParameterFileError
    """
    import tomllib
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ParameterFileError(f"--params {path}: {err.strerror or err}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ParameterFileError(f"--params {path}: not valid TOML ({err})") from None
    out = {}
    for fmu, values in table.items():
        if not isinstance(values, dict):
            raise ParameterFileError(f"--params {path}: {fmu} = {values!r} is not a table [FMU] of name = value")
        for name, value in values.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterFileError(f"--params {path}: {fmu}.{name} = {value!r} must be a finite number")
            out.setdefault(fmu, {})[name] = value
    return out


def write_values(path: Path, fmu: str, values: dict, comment: str = "") -> Path:
    """Write one ``[fmu]`` table (exact values: ``repr``).

    Returns
    -------
    pathlib.Path
    """
    lines = [f"# {comment}"] if comment else []
    lines += [f"[{fmu}]"] + [f"{name} = {float(value)!r}" for name, value in values.items()]
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def assignments(paths) -> list[tuple[str, str, str, str]]:
    """The entries of parameter files as (fmu, name, value text, the file), in order (a later file wins).

    Returns
    -------
    list of tuple
    """
    out = []
    for path in paths:
        for fmu, values in read_values(path).items():
            out += [(fmu, name, repr(value), str(path)) for name, value in values.items()]
    return out
