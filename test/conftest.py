"""
Test environment: the ament index, loopback-only DDS and a ROS domain of the run's own.

These must be set before anything initialises rclpy, and are inherited by the subprocesses
(nodes, CLIs) that tests start.
"""

import atexit
import contextlib
import dataclasses
import itertools
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from domain_coordinator import domain_id

sys.path.insert(0, os.path.dirname(__file__))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# Caches the tools write outside a model's folder (dense fronts of other grid sizes) go into the
# run's own temporary folder, not the user's ~/.cache.
os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="hypermorl-test-cache-")
atexit.register(shutil.rmtree, os.environ["XDG_CACHE_HOME"], True)
os.environ.pop("RMW_IMPLEMENTATION", None)

# A script starts a background job (`./quickstart.sh test &`) with SIGINT ignored, and an
# ignored signal stays ignored across exec: every tool and node a test started would then
# ignore the Ctrl-C that the tests send them.  A handled one is reset to the default on exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _domains_but(taken: str | None):
    """Return domain_coordinator's candidates: 1..100 from a per-process start, not ``taken``."""
    candidates = (n % 100 + 1 for n in itertools.count(os.getpid()))
    return (d for d in candidates if str(d) != taken).__next__


# The run holds its domain for as long as it runs (ROS's domain_coordinator, as launch_testing
# uses it: a port per domain), so two test runs on one machine never share one, and it is never
# the domain exported in the shell, where the developer's own nodes may be running.
_DOMAIN = contextlib.ExitStack()
os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN.enter_context(
    domain_id(_domains_but(os.environ.get("ROS_DOMAIN_ID")))))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark the tests that drive the browser (ros, ray and slow are marked beside the tests)."""
    for item in items:
        if "browser" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.browser)


@pytest.fixture(autouse=True)
def _no_node_outlives_its_test():
    """No node of a test runs on into the next, whichever assertion failed."""
    yield
    helpers = sys.modules.get("ros_helpers")  # (only tests that start nodes import it)
    if helpers is not None:
        helpers.reap_nodes()


@pytest.fixture
def untrained_model_file(tmp_path: Path):
    """
    Return a factory of untrained model files.

    ``untrained_model_file(problem)`` writes an untrained model of that problem (an id or a
    robot file; real size, θ depending on ω) into the test's folder and returns the file.
    """
    from hypermorl_ros.training.untrained import untrained_model

    def make(problem: str = "MO-Swimmer-v2") -> Path:
        name = Path(problem).stem  # (a robot file's path: never beside the robot file)
        return untrained_model(problem).save(tmp_path / f"{name}-untrained.safetensors")

    return make


@pytest.fixture
def hopper_model():
    """
    Return an untrained MO-Hopper-v2 model whose statistics and config are all distinctive.

    A file round trip that dropped or swapped one of them would show.
    """
    from hypermorl_ros.training.untrained import untrained_model

    return dataclasses.replace(
        untrained_model("MO-Hopper-v2", w_scale=0.01), obs_mean=np.arange(11) * 0.1,
        obs_var=np.ones(11) * 2.0, obs_count=123.0, obj_var=np.array([3.0, 4.0]),
        obj_count=77.0, training_config={"seed": 3, "ppo": {"clip": 0.2}})


@pytest.fixture
def three_objective_model(tmp_path: Path) -> Path:
    """Return the shipped MO-Hopper-v3 model, else the authors' checkpoint imported (or skip)."""
    from hypermorl_ros.shipped import shipped_model_path

    shipped = shipped_model_path("MO-Hopper-v3")
    if shipped is not None:
        return shipped
    from hypermorl_ros.evaluation.importer import import_reference
    from reference_data import reference_path

    checkpoint = reference_path("upstream-checkpoints", "MO-Hopper-v3")
    return import_reference(checkpoint).save(tmp_path / "model.safetensors")


@pytest.fixture(scope="module")
def browser():
    """Headless Debian chromium through its chromedriver (installed by quickstart.sh test)."""
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    from explorer_helpers import CHROMEDRIVER, CHROMIUM

    missing = [path for path in (CHROMIUM, CHROMEDRIVER) if not shutil.which(path)]
    if missing:
        pytest.skip(f"{', '.join(missing)} not installed (apt-get install chromium "
                    "chromium-driver; quickstart.sh test does it as root)")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--window-size=1400,860"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()
