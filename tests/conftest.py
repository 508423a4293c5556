"""Shared fixtures: the FMUs are built once per session (skipped when up to date)."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def fmu_dir() -> Path:
    import build_fmus
    out = ROOT / "build" / "fmus"
    build_fmus.build(out)
    return out


@pytest.fixture(scope="session")
def plant_values():
    from hydroservo import parameters as P
    values = P.default_plant_parameters()
    values.update({p.name: p.default for p in P.PLANT_INITIAL})
    return values
