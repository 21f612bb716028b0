"""Run output: VTK snapshots (meshio ``.vtu``) with ``.pvd`` time series, CSV tables, run.json.

Every file is written to a temporary name in its folder and renamed, so an
interrupted run never leaves a half-written file.  Nothing here imports
Taichi.
"""

from breakdem.output.pvd import PvdCollection, read_pvd
from breakdem.output.run_info import REFERENCES, run_record
from breakdem.output.tables import CsvTable, passing_fractions
from breakdem.output.vtk import Surface, particle_mesh, plane_in_box, square, surfaces_mesh, write_vtu
from breakdem.output.writer import RunOutput

__all__ = ["CsvTable", "PvdCollection", "REFERENCES", "RunOutput", "Surface", "particle_mesh",
           "passing_fractions", "plane_in_box", "read_pvd", "run_record", "square", "surfaces_mesh",
           "write_vtu"]
