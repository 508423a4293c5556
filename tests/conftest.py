"""Shared fixtures: both FMU sets are built once per session (skipped when up to date)."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def built() -> dict:
    """The build's folders: {"python", "native", "ssp", "ssp-native"}."""
    import build_fmus
    return build_fmus.build(ROOT / "build", quiet=True)


@pytest.fixture(scope="session")
def fmu_dir(built) -> Path:
    """The pythonfmu FMUs."""
    return built["python"]


@pytest.fixture(scope="session")
def native_dir(built) -> Path:
    """The native FMUs."""
    return built["native"]


@pytest.fixture(scope="session", params=["python", "native"])
def any_fmu_dir(request, built) -> Path:
    """Each FMU set in turn."""
    return built[request.param]


@pytest.fixture(scope="session")
def plant_values():
    """The Plant's parameters by name (Table 1 in SI and the rest)."""
    from hydroservo import parameters as P
    return P.default_plant_parameters()
