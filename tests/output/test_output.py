"""Output writers: VTK through meshio read back with meshio and pyvista, .pvd series, atomic
writes, CSV tables that survive interruption, run.json.  No Taichi."""

import json
import pathlib

import meshio
import numpy as np
import pytest
import pyvista

from breakdem.output import (CsvTable, PvdCollection, RunOutput, particle_mesh, passing_fractions,
                             plane_in_box, read_pvd, square, write_vtu)
from breakdem.output import atomic
from breakdem.output.vtk import box_faces

ARRAYS = ("radius_m", "diameter_m", "velocity_m_s", "angular_velocity_rad_s", "fracture_energy_J_kg",
          "damage", "generation", "parent_id", "family", "material", "id")


def _particles(n, seed=0, t=0.0):
    rng = np.random.default_rng(seed)
    return {
        "id": np.arange(n) + 100,
        "position": rng.random((n, 3)) + t,
        "velocity": rng.normal(size=(n, 3)),
        "angular_velocity": rng.normal(size=(n, 3)),
        "radius": rng.uniform(1e-3, 2e-3, n),
        "mass": rng.uniform(1e-5, 2e-5, n),
        "material": np.zeros(n, dtype=int),
    }


def test_particle_vtu_round_trip_meshio_and_pyvista(tmp_path):
    p = _particles(7)
    path = tmp_path / "p.vtu"
    write_vtu(path, particle_mesh(p))
    back = meshio.read(path)
    assert set(ARRAYS) <= set(back.point_data)
    # binary XML stores float64 exactly: compare bit for bit
    np.testing.assert_array_equal(back.points, p["position"])
    np.testing.assert_array_equal(back.point_data["velocity_m_s"], p["velocity"])
    np.testing.assert_array_equal(back.point_data["diameter_m"], 2 * p["radius"])
    np.testing.assert_array_equal(back.point_data["id"], p["id"])
    assert np.all(back.point_data["parent_id"] == -1) and np.all(back.point_data["generation"] == 0)
    assert np.all(np.isnan(back.point_data["fracture_energy_J_kg"]))   # not sampled: NaN, not 0
    grid = pyvista.read(path)
    assert grid.n_points == 7 and grid.n_cells == 7
    np.testing.assert_array_equal(grid.point_data["radius_m"], p["radius"])
    assert grid.point_data["angular_velocity_rad_s"].shape == (7, 3)


def test_empty_particle_snapshot_is_valid(tmp_path):
    # (meshio 5.3's reader cannot decode zero-length compressed arrays; VTK, hence pyvista and
    # ParaView, reads the file: it is valid)
    path = tmp_path / "p.vtu"
    write_vtu(path, particle_mesh(_particles(0)))
    grid = pyvista.read(path)
    assert grid.n_points == 0 and "radius_m" in grid.point_data


def test_plane_clipped_to_box_is_the_exact_section():
    # axis-aligned plane z = 0.3 in the unit box: the quad of the box's cross-section
    s = plane_in_box((0, 0, 0.3), (0, 0, 1), (0, 0, 0), (1, 1, 1), body=2)
    assert s.cells[0][0] == "quad"
    np.testing.assert_allclose(s.points[:, 2], 0.3)
    assert sorted(map(tuple, np.round(s.points[:, :2], 12))) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # the plane x + y + z = 1.5 cuts the unit cube in a regular hexagon of side sqrt(2)/2
    h = plane_in_box((0.5, 0.5, 0.5), (1, 1, 1), (0, 0, 0), (1, 1, 1), body=0)
    assert h.cells[0][0] == "polygon" and len(h.points) == 6
    np.testing.assert_allclose(h.points.sum(axis=1), 1.5, atol=1e-12)
    ring = np.roll(h.points, -1, axis=0) - h.points          # consecutive corners: a convex ring
    np.testing.assert_allclose(np.linalg.norm(ring, axis=1), np.sqrt(2) / 2, rtol=1e-12)
    assert plane_in_box((0, 0, 5), (0, 0, 1), (0, 0, 0), (1, 1, 1), body=0) is None


def test_square_and_box_surfaces(tmp_path):
    sq = square((0, 0, 0.1), (0, 0, -1), 0.2, body=3)
    np.testing.assert_allclose(sq.points[:, 2], 0.1)
    np.testing.assert_allclose(np.ptp(sq.points[:, :2], axis=0), [0.2, 0.2])
    from breakdem.output.vtk import surfaces_mesh
    path = tmp_path / "w.vtu"
    write_vtu(path, surfaces_mesh([sq, box_faces((0, 0, 0), (1, 2, 3), body=4)]))
    grid = pyvista.read(path)
    assert grid.n_cells == 7
    assert sorted(set(grid.cell_data["body"])) == [3, 4]
    # the box's faces enclose its area: 2 (1*2 + 2*3 + 1*3) = 22 m², the square 0.04 m²
    assert grid.compute_cell_sizes()["Area"].sum() == pytest.approx(22.04, rel=1e-12)


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    target = tmp_path / "a.txt"
    atomic.write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]   # no temporary left behind


def test_pvd_times_and_reopen(tmp_path):
    pvd = PvdCollection(tmp_path / "s.pvd")
    for i, t in enumerate([0.0, 1e-5, 2.5e-5]):
        f = tmp_path / "s" / f"s_{i:06d}.vtu"
        write_vtu(f, particle_mesh(_particles(3)))
        pvd.add(t, f)
    entries = read_pvd(tmp_path / "s.pvd")
    assert entries == [(0.0, "s/s_000000.vtu"), (1e-5, "s/s_000001.vtu"), (2.5e-5, "s/s_000002.vtu")]
    again = PvdCollection(tmp_path / "s.pvd")
    again.truncate_after(1e-5)
    assert [t for t, _ in read_pvd(tmp_path / "s.pvd")] == [0.0, 1e-5]


def test_pvd_opens_as_time_series_in_pyvista(tmp_path):
    out = RunOutput(tmp_path)
    for k, t in enumerate([0.0, 0.5, 1.0]):
        out.snapshot(t, _particles(4 + k, t=t))
    reader = pyvista.get_reader(str(tmp_path / "particles.pvd"))
    assert reader.time_values == [0.0, 0.5, 1.0]
    for k, t in enumerate(reader.time_values):
        reader.set_active_time_value(t)
        block = reader.read()
        grid = block[0] if hasattr(block, "n_blocks") else block
        assert grid.n_points == 4 + k
        assert "diameter_m" in grid.point_data


def test_csv_table_drops_cut_line_and_later_rows(tmp_path):
    path = tmp_path / "t.csv"
    table = CsvTable.open(path, ("time_s", "x"))
    table.append([[0.0, 1.0], [1.0, 2.0], {"time_s": 2.0, "x": 3.0}])
    with open(path, "a") as handle:
        handle.write("3.0,4")          # a row cut off by a kill: no newline
    CsvTable.open(path, ("time_s", "x"), resume_time=1.5).append([[1.5, 9.0]])
    assert path.read_text() == "time_s,x\n0.0,1.0\n1.0,2.0\n1.5,9.0\n"
    with pytest.raises(ValueError, match="columns"):
        CsvTable.open(path, ("time_s", "y"), resume_time=1.0)
    with pytest.raises(ValueError, match="expected 2"):
        table.append([[1.0]])


def test_csv_table_writes_numpy_scalars_as_plain_numbers(tmp_path):
    # numpy 2 reprs np.float64(0.1) as "np.float64(0.1)": the table must write 0.1,
    # exactly (repr of a float round-trips), and numpy integers as integers
    path = tmp_path / "t.csv"
    table = CsvTable.open(path, ("time_s", "count"))
    table.append([[np.float64(0.1), np.int64(3)], [np.float32(0.5), 4]])
    assert path.read_text() == "time_s,count\n0.1,3\n0.5,4\n"


def test_passing_fractions_of_spheres_and_fines():
    d = np.array([0.03, 0.02, 0.01])
    m = np.array([3.0, 2.0, 1.0])
    # a sphere passes when its diameter is below the aperture
    assert passing_fractions(d, m, [0.04, 0.025, 0.015, 0.005]) == [1.0, 0.5, 1 / 6, 0.0]
    with_fines = passing_fractions(d, m, [0.005], fines=([0.001], [2.0]))
    assert with_fines == [0.25]


def test_run_output_folder(tmp_path):
    out = RunOutput(tmp_path, sieves_m=(0.02, 0.01))
    walls = [plane_in_box((0, 0, 0), (0, 0, 1), (-1, -1, -1), (1, 1, 1), body=0)]
    out.snapshot(0.0, _particles(3), {"walls": walls, "striker": [square((0, 0, 1), (0, 0, -1), .1, 1)]})
    out.record_striker(0.0, 1.0, -2.0, 0.0)
    out.record_energy(0.0, {"kinetic_translational": 1.0, "elastic_normal": 0.0})
    out.record_size_distribution(0.0, [0.015, 0.005], [1.0, 1.0])
    out.ensure_tables()
    out.write_run_json({"seed": 3, "scene": {"x": 1}})
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["breakage_events.csv", "energy.csv", "particles", "particles.pvd", "run.json",
                     "size_distribution.csv", "striker", "striker.csv", "striker.pvd", "walls",
                     "walls.pvd"]
    assert (tmp_path / "size_distribution.csv").read_text().splitlines() == [
        "time_s,passing_20_mm,passing_10_mm", "0.0,1.0,0.5"]
    assert (tmp_path / "energy.csv").read_text().splitlines()[0] == \
        "time_s,elastic_normal_J,kinetic_translational_J"
    assert json.loads((tmp_path / "run.json").read_text())["seed"] == 3
    assert not [p for p in tmp_path.rglob(".*tmp*")]      # no temporary files left


def test_scene_walls_are_drawn_where_the_bodies_are(tmp_path):
    """BuiltScene.surfaces on a scripted engine state (no Taichi): the anvil square, a plane clipped
    to the domain, a box's faces and a mesh moved by its body's displacement."""
    from types import SimpleNamespace

    from breakdem.run.build import BuiltScene
    from breakdem.scene import scene_from_dict
    from breakdem.scene.placement import place_particles

    points = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0.0]])
    meshio.write(tmp_path / "tri.stl", meshio.Mesh(points, [("triangle", np.array([[0, 1, 2]]))]))
    raw = {"scene": {"name": "walls"}, "stop": {"duration_s": 1.0},
           "materials": [{"name": "steel", "density_kg_m3": 7850.0, "young_modulus_Pa": 2e11,
                          "poisson_ratio": 0.3}],
           "particles": [{"kind": "single", "material": "steel", "position_m": [0, 0, 0.05],
                          "radius_m": 0.01}],
           "geometry": [{"kind": "anvil", "material": "steel", "size_m": 0.2},
                        {"kind": "plane", "material": "steel", "point_m": [0, 0, 0.1], "normal": [0, 0, -1]},
                        {"kind": "box", "material": "steel", "lower_m": [-0.1, -0.1, 0], "upper_m": [0.1, 0.1, 0.2]},
                        {"kind": "mesh", "material": "steel", "file": "tri.stl"}],
           "domain": {"lower_m": [-0.2, -0.2, -0.1], "upper_m": [0.2, 0.2, 0.3]}}
    scene = scene_from_dict(raw, "walls.toml", tmp_path)
    from breakdem.geometry.mesh import load_mesh

    handles = ["anvil", "plane", "box", SimpleNamespace(body="mesh body", mesh=load_mesh(tmp_path / "tri.stl"))]
    states = {"plane": {"position": np.array([0, 0, 0.12])},   # the plane body moved up by 2 cm
              "mesh body": {"displacement": np.array([0, 0, 0.03])}}
    sim = SimpleNamespace(body=lambda h: states[h])
    built = BuiltScene(scene=scene, sim=sim, material_ids={"steel": 0}, placed=place_particles(scene),
                       domain=(np.array(scene.domain.lower), np.array(scene.domain.upper)),
                       walls=[(i, g, h) for i, (g, h) in enumerate(zip(scene.geometry, handles))])
    walls = built.surfaces()["walls"]
    assert [w.body for w in walls] == [0, 1, 2, 3]
    np.testing.assert_allclose(walls[0].points[:, 2], 0.0)
    np.testing.assert_allclose(np.ptp(walls[0].points[:, :2], axis=0), [0.2, 0.2])
    np.testing.assert_allclose(walls[1].points[:, 2], 0.12)                      # where the body is
    np.testing.assert_allclose(np.ptp(walls[1].points[:, :2], axis=0), [0.4, 0.4])   # the domain's section
    assert walls[2].cells[0][1].shape == (6, 4)
    corners = walls[3].points[walls[3].cells[0][1][0]]     # the triangle (vertices merged, reordered)
    np.testing.assert_allclose(sorted(map(tuple, corners)), sorted(map(tuple, points + [0, 0, 0.03])),
                               atol=1e-9)                     # STL stores float32
    assert built.surfaces()["striker"] == []


def test_snapshots_and_tables_are_fsynced_at_make_durable_not_one_by_one(tmp_path, monkeypatch):
    """A run's writes skip the per-file fsync (milliseconds each); make_durable, which the runner
    calls before each checkpoint, fsyncs every file written since and the folders of the renames."""
    import os

    synced = []
    real_fsync = os.fsync

    def recording_fsync(descriptor):
        synced.append(pathlib.Path(os.readlink(f"/proc/self/fd/{descriptor}")))
        real_fsync(descriptor)

    monkeypatch.setattr(os, "fsync", recording_fsync)
    tmp_path = tmp_path.resolve()
    out = RunOutput(tmp_path, sieves_m=(0.02, 0.01))
    for k, t in enumerate([0.0, 0.5]):
        out.snapshot(t, _particles(3, t=t))
        out.record_mass(t, 1.0)
    assert synced == []
    out.make_durable()
    written = {tmp_path / "particles.pvd", tmp_path / "mass.csv", tmp_path / "particles" / "particles_000000.vtu",
               tmp_path / "particles" / "particles_000001.vtu"}
    assert {p.resolve() for p in synced} == written | {tmp_path, tmp_path / "particles"}
    synced.clear()
    out.snapshot(1.0, _particles(3, t=1.0))
    out.make_durable()   # the new snapshot, the rewritten .pvd and the appended table (not the old snapshots)
    assert {p.resolve() for p in synced} == {tmp_path / "particles.pvd", tmp_path / "mass.csv",
                                             tmp_path / "particles" / "particles_000002.vtu", tmp_path,
                                             tmp_path / "particles"}


def test_a_snapshot_equal_to_the_last_one_of_its_series_reuses_its_file_also_after_a_resume(tmp_path):
    """A wall that has not moved is written once: the .pvd lists that file at every time until the
    wall changes (the next file is numbered by its first entry).  A resumed folder (cut at 0.25 s)
    drops the files written after the cut and goes on reusing the last listed file, so that it ends
    as an uninterrupted run's."""
    still = {"walls": [square((0, 0, 0), (0, 0, 1), 1.0, 0)]}
    moved = {"walls": [square((0, 0, 0.5), (0, 0, 1), 1.0, 0)]}

    def run(directory, times, resume_time=None):
        out = RunOutput(directory, resume_time=resume_time)
        for t in times:
            out.snapshot(t, _particles(2, t=t), moved if t >= 0.4 else still)
        return out

    whole = tmp_path / "whole"
    run(whole, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    walls = read_pvd(whole / "walls.pvd")
    assert [name for _, name in walls] == ["walls/walls_000000.vtu"] * 4 + ["walls/walls_000004.vtu"] * 2
    assert sorted(p.name for p in (whole / "walls").iterdir()) == ["walls_000000.vtu", "walls_000004.vtu"]
    assert len(list((whole / "particles").iterdir())) == 6           # moving particles: a file each

    cut = tmp_path / "cut"
    run(cut, [0.0, 0.1, 0.2, 0.3, 0.4])       # went on past the checkpoint at 0.25 s, then stopped
    run(cut, [0.3, 0.4, 0.5], resume_time=0.25)
    for name in ("walls.pvd", "particles.pvd"):
        assert (cut / name).read_text() == (whole / name).read_text()
    for series in ("walls", "particles"):
        assert sorted(p.name for p in (cut / series).iterdir()) == sorted(p.name for p in (whole / series).iterdir())


def test_the_pvd_of_a_run_is_rewritten_at_most_once_per_interval_and_complete_at_each_flush(tmp_path):
    """With pvd_rewrite_interval_s (the runner's), RunOutput rewrites a series' .pvd at most that
    often while snapshots come (each rewrite is a whole atomic file: the run is readable while it
    goes on); make_durable (before each checkpoint and at the end) and flush (on a failure) list
    them all.  Without it, after every snapshot."""
    out = RunOutput(tmp_path, pvd_rewrite_interval_s=3600.0)
    for k in range(4):
        out.snapshot(0.1 * k, _particles(2, t=k))
    assert [t for t, _ in read_pvd(tmp_path / "particles.pvd")] == [0.0]      # the first one, then none
    out.make_durable()
    assert [t for t, _ in read_pvd(tmp_path / "particles.pvd")] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    out.snapshot(0.4, _particles(2, t=4))
    out.flush()
    assert len(read_pvd(tmp_path / "particles.pvd")) == 5
    every = RunOutput(tmp_path / "every")
    for k in range(3):
        every.snapshot(0.1 * k, _particles(2, t=k))
        assert len(read_pvd(tmp_path / "every" / "particles.pvd")) == k + 1
