"""The cell's process launcher, now in pivot_bringup (pivot_bringup.cell_launcher, built from
pivot_bringup.cell_description): re-exported here for the tests, the demo and the benches that
import it from pivot_executor."""

from pivot_bringup.cell_description import ROLES
from pivot_bringup.cell_launcher import Cell, cell_clock_topic, cell_pads, executable

__all__ = ['Cell', 'ROLES', 'cell_clock_topic', 'cell_pads', 'executable']
