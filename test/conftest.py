"""Shared fixtures of the workspace integration tests."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

WORKSPACE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
