"""Test-wide settings: one torch thread, as every run uses (and fast on a loaded machine); no
test reads or writes the calibration of the user who runs it."""

# first: importing ugvbench holds numpy's SIMD dispatch (ugvbench.simd), which torch's import of
# numpy would settle otherwise; the tests run as `ugvbench run` and its workers do
import ugvbench  # noqa: F401

# isort: split
import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(autouse=True)
def _no_user_calibration(monkeypatch, tmp_path_factory):
    """``UGVBENCH_TIMINGS`` points at a file of the test's own (absent until a test saves one)."""
    path = tmp_path_factory.mktemp("calibration") / "timings.json"
    monkeypatch.setenv("UGVBENCH_TIMINGS", str(path))
