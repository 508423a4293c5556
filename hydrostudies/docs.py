"""The generated parts of the documentation: the FMU variable tables of docs/variables.md.

    python -m hydrostudies.docs [--fmu-dir build/fmus-native]

rewrites the section between the ``fmu-tables`` markers from the FMUs' modelDescriptions
(``cosim describe``); ``tests/test_readme.py`` checks that the tables of the FMUs the page lists match
the FMU sets.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from cosim.describe import tables
from fmus.controller import CONTROLLERS

PAGE = Path(__file__).resolve().parents[1] / "docs" / "variables.md"
START, END = "<!-- fmu-tables:start -->\n", "<!-- fmu-tables:end -->"


def names() -> list[str]:
    """Every FMU of the project, in the page's order (the Reference, the registered controllers, the Plant): what
    ``python -m hydrostudies.docs`` writes.

    Returns
    -------
    list of str
    """
    return ["Reference", *(c.fmu for c in CONTROLLERS.values()), "Plant"]


def listed(text: str | None = None) -> list[str]:
    """The FMUs the page has tables of, in its order: the published ones.  A controller whose folder was added
    since is not among them until the page is rewritten (so adding it touches nothing outside its folder).

    Returns
    -------
    list of str
    """
    return re.findall(r"^#### (\w+)\.fmu$", written() if text is None else text, flags=re.M)


def section(fmu_dir: Path, models=None) -> str:
    """The variable tables of the FMUs in ``fmu_dir`` (``models``, or :func:`names`).

    Returns
    -------
    str
    """
    return tables([Path(fmu_dir) / f"{n}.fmu" for n in (names() if models is None else models)])


def written() -> str:
    """The section as the page has it.

    Returns
    -------
    str
    """
    return PAGE.read_text().split(START)[1].split(END)[0]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Rewrite the FMU variable tables of docs/variables.md.")
    parser.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus-native")
    args = parser.parse_args(argv)
    text = PAGE.read_text()
    head, rest = text.split(START)
    PAGE.write_text(head + START + section(args.fmu_dir) + END + rest.split(END)[1])
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
