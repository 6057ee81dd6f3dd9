import os
from pathlib import Path

# Test workers and the commands they start share two cores: numba's OpenMP threads spinning
# while they wait would take them from each other (a kit check ran 50 times slower), so they
# sleep. Set before the first parallel loop of this process and of its children.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# the fuzzy grid tables the tests build are kept beside the clone's other test caches, not in
# the user's home (shared by the test workers)
os.environ.setdefault("FUSIONSTEREO_TABLE_CACHE",
                      str(Path(__file__).resolve().parents[1] / ".pytest_cache" / "fuzzy-tables"))

import numpy as np
import pytest
from hypothesis import settings

from fusionstereo.plugin.registry import get_registry

from fixtures import synthetic_pair
from fixtures import rulebase_file, study_file  # noqa: F401  (fixtures: files from one base)

# CI runs the same examples every time; locally hypothesis explores
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "middlebury-2005"
if not SHARED.is_dir():  # CI lays shared/ beside the clone
    SHARED = Path(os.environ.get("FUSIONSTEREO_SHARED_DATA", SHARED))


def pytest_configure(config):
    """Compile the plugins' numba kernels once, in the controller, before xdist's workers
    start: they then load them from numba's cache instead of each compiling them. Each worker
    takes its share of the cores, as a study's workers do (W workers with every core each
    would run W x cores threads, and numba's pool slows to a crawl)."""
    from fusionstereo.matching.threads import available_cores, set_threads
    worker = getattr(config, "workerinput", None)
    if worker is None:
        from fusionstereo.testing.warm import warm_up
        warm_up()
    else:
        set_threads(max(1, available_cores() // int(worker.get("workercount", 1))))


@pytest.fixture(scope="session")
def registry():
    return get_registry()


@pytest.fixture(scope="session")
def shift_pair(registry):
    """Integer fronto-parallel synthetic pair: exact shifts inside each object."""
    return synthetic_pair(96, 72, 10, seed=3, integer=True)


@pytest.fixture(scope="session")
def motorcycle(registry):
    return registry.create("dataset", "motorcycle").load("motorcycle")


@pytest.fixture(scope="session")
def shared_scenes():
    if not SHARED.is_dir():
        if os.environ.get("CI"):  # CI lays shared/ beside the clone: missing data is a failure
            pytest.fail(f"shared Middlebury scenes not found at {SHARED}")
        pytest.skip(f"shared Middlebury scenes not found at {SHARED}")
    return SHARED


def rng(seed=0):
    return np.random.default_rng(seed)
