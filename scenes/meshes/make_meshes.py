"""Generate the bundled wall meshes of breakdem (binary STL, coordinates in metres).

Run from anywhere: ``python scenes/meshes/make_meshes.py [--out DIR]`` (default:
this folder).  The shapes come from pyvista's geometric sources, triangulated,
and are written with meshio; ``tests/geometry/test_mesh.py`` checks that this script
reproduces the committed files and that each one loads.

- ``anvil_plate_80mm.stl``: flat square plate 80 mm x 80 mm in z = 0, centred
  on the origin, 8 x 8 quads split into 128 triangles, normals +z (open mesh:
  two-sided contact).
- ``flat_striker_d60mm.stl``: closed cylinder of diameter 60 mm and height
  30 mm, axis z, flat striking face in z = 0, centred on the axis; the body
  origin is the centre of the striking face.
- ``ball_striker_r25mm.stl``: closed icosphere of radius 25 mm (1280
  triangles, vertices on the sphere), centred on the origin.
- ``box_100mm.stl``: closed cube of side 100 mm, x and y in [-50, 50] mm,
  z in [0, 100] mm (12 triangles).
"""

import argparse
import pathlib

import meshio
import numpy as np
import pyvista as pv

HERE = pathlib.Path(__file__).resolve().parent


def shapes():
    """name -> pyvista PolyData (triangles only), coordinates in metres."""
    return {
        "anvil_plate_80mm.stl": pv.Plane(center=(0.0, 0.0, 0.0), direction=(0.0, 0.0, 1.0), i_size=0.08,
                                         j_size=0.08, i_resolution=8, j_resolution=8),
        "flat_striker_d60mm.stl": pv.Cylinder(center=(0.0, 0.0, 0.015), direction=(0.0, 0.0, 1.0),
                                              radius=0.03, height=0.03, resolution=48, capping=True),
        "ball_striker_r25mm.stl": pv.Icosphere(radius=0.025, center=(0.0, 0.0, 0.0), nsub=3),
        "box_100mm.stl": pv.Box(bounds=(-0.05, 0.05, -0.05, 0.05, 0.0, 0.1)),
    }


def write_all(out: pathlib.Path):
    out.mkdir(parents=True, exist_ok=True)
    for name, surface in shapes().items():
        surface = surface.triangulate().clean()
        faces = surface.faces.reshape(-1, 4)
        assert np.all(faces[:, 0] == 3), name
        meshio.write(out / name, meshio.Mesh(np.asarray(surface.points, dtype=float),
                                             [("triangle", faces[:, 1:])]), binary=True)
        print(f"{out / name}: {faces.shape[0]} triangles")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=HERE, help="output folder (default: this one)")
    write_all(parser.parse_args().out)
