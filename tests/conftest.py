"""Test-wide settings."""

import pytest
import torch

# The networks here are tiny: one thread is fastest, and avoids oversubscribing the machine's cores.
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _no_process_cap(monkeypatch):
    """The unit tests start the pools they ask for, whatever the shell sets (``RLCOURSE_MAX_PROCESSES`` caps a
    chapter's pools under the test command; a test that wants the cap sets it)."""
    monkeypatch.delenv("RLCOURSE_MAX_PROCESSES", raising=False)
