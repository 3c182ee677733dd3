"""Fixtures of the planner core tests."""

import pytest

from part_builders import NOTCHED_OUTLINE, extrusion, mesh_part


@pytest.fixture
def notched_part():
    return mesh_part(extrusion(NOTCHED_OUTLINE, 30.0))
