"""Every agent test runs in its own temporary folder: skrl's agents create experiment folders in the cwd."""

import pytest


@pytest.fixture(autouse=True)
def _in_a_temporary_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
