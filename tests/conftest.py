"""Shared fixtures: the real data folder beside the repository, and import paths.

``tests/`` is put on ``sys.path`` so that tests import the plain helper modules
``synthetic`` (small surfaces and meshes) and ``judges`` (external programs).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

#: ../shared/data beside the repository (never copied into it).
SHARED_DATA = TESTS.parents[0].parent / "shared" / "data"


def shared_data_path() -> Path:
    """The real data folder; raises (so the test fails) when it is missing."""
    if not (SHARED_DATA / "README.md").is_file():
        raise FileNotFoundError(
            f"real test data not found at {SHARED_DATA}; expected the shared data folder "
            "beside the repository (../shared/data)"
        )
    return SHARED_DATA


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path to ``../shared/data``; the test fails loudly if it is absent."""
    return shared_data_path()


@pytest.fixture(scope="session")
def niosh_voxels(shared_data):
    """The sealed deadspace of the shared NIOSH head and mask on 0.8 mm voxels (``deadspace_voxels``)."""
    from deadspace_voxels import sealed_deadspace

    return sealed_deadspace(shared_data / "headforms" / "niosh_medium_20k.stl",
                            shared_data / "respirators" / "invert_m_on_niosh_medium.stl", size_mm=0.8)
