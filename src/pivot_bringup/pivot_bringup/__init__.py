"""Bringup of the feeding cell: config/cell.yaml, cell_description, launch files."""
