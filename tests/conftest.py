"""Shared fixtures: both FMU sets and their packages are built once per session (skipped when up to date).

The build takes a file lock, so pytest-xdist's workers build once between them and each finds the other's
work done.
"""
import fcntl
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


#: The default mass of the Plant of :func:`other_build`.
OTHER_MASS = 50.0


def _locked(make):
    (ROOT / "build").mkdir(exist_ok=True)
    with open(ROOT / "build" / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            return make()
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def built() -> dict:
    """The build's folders: {"python", "native", "ssp", "ssp-native", "cross-check"}."""
    import build_fmus
    return _locked(lambda: build_fmus.build(ROOT / "build", quiet=True))


@pytest.fixture(scope="session")
def other_build(built) -> dict:
    """A second build, of the Plant with another default mass (so another bundle and another binary, as an older
    version would be): {"python", "native"}, built once for every worker (build/other-plant), for linux64 only:
    its tests load it here (half the build's time was its win64 binaries, which nothing loads)."""
    from dataclasses import replace

    from fmus import build as fmu_build
    from fmus.plant import PLANT
    heavier = replace(PLANT, variables=tuple(v.with_start(OTHER_MASS) if v.name == "M" else v for v in PLANT.variables))
    here = fmu_build.Variant("release", platforms=("linux64",))
    # the build's store of objects: the equations, laws and component layer are those of the build, compiled
    return _locked(lambda: fmu_build.build(ROOT / "build" / "other-plant", models=[heavier], log=None,
                                           kinds=("python", "native"), variant=here,
                                           objects=ROOT / "build" / fmu_build.OBJECTS))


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
    from fmus.plant import default_plant_parameters
    return default_plant_parameters()


#: the groups of whole modules that one test worker takes at once, longest first (some 50 and 25 s): handed out
#: first, so that neither is the last thing a worker does while the other has finished.  In each, the tests that
#: need no FMUs go first: on a fresh tree the other worker builds them meanwhile (the build's lock), where a test
#: that needs them would wait
FIRST = ("derivations", "registry")


def pytest_collection_modifyitems(items):
    # the tests on the shared local cluster take one test worker, which starts the cluster once (three processes
    # importing the studies: some 4 s of CPU, and their ticks while the session lasts)
    for item in items:
        if "dask_scheduler" in getattr(item, "fixturenames", ()) and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group("cluster"))

    def rank(item) -> tuple:
        group = item.get_closest_marker("xdist_group")
        name = (group.args[0] if group.args else group.kwargs.get("name")) if group is not None else None
        if name not in FIRST:
            return len(FIRST), 0
        return FIRST.index(name), "built" in getattr(item, "fixturenames", ())
    items.sort(key=rank)  # stable: each module's tests in their order


@pytest.fixture(scope="session")
def dask_scheduler() -> str:
    """The address of a local Dask cluster of two worker processes, started once, by the one test worker that runs
    the tests that ask for it (``pytest_collection_modifyitems``): the tests that compare a study's rows on a
    cluster with its rows in process (a cluster's start and its workers' imports are some 4 s of CPU each time).
    The tests of the local cluster's own life cycle (``--workers``, a worker killed, Ctrl-C) start their own."""
    from hydrostudies.cluster import Cluster
    with Cluster("local", 2) as cluster:
        yield cluster._cluster.scheduler_address

