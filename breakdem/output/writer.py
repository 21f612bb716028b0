"""The output folder of a run: VTK series with their ``.pvd``, CSV tables, ``run.json``.

Layout of ``DIR``::

    run.json                  scene, seed, backend, precision, versions, references
    particles.pvd             time series of particles/particles_NNNNNN.vtu
    walls.pvd                 time series of walls/walls_NNNNNN.vtu (planes, boxes, anvil, meshes, target)
    striker.pvd               time series of striker/striker_NNNNNN.vtu (when there is a striker)
    striker.csv, energy.csv, size_distribution.csv, mass.csv, breakage_events.csv, feed_outcomes.csv
    checkpoints/              written by the runner

:class:`RunOutput` takes plain numpy data (the dicts of
``Simulation.particles()`` and surfaces from :mod:`breakdem.output.vtk`),
so it is tested without Taichi.

A series' ``.pvd`` is rewritten after every snapshot, or, with ``pvd_rewrite_interval_s``
(the runner: PVD_REWRITE_INTERVAL_S), at most that often while snapshots come and at every
:meth:`RunOutput.flush` (the runner's: before each checkpoint, at the end, on a failure).

A snapshot of a series that equals the series' last one (a wall that has not moved, particles
at rest) is not written again: the ``.pvd`` lists the last file at the new time too.

Snapshots, tables and ``.pvd`` files are written atomically but not fsynced
one by one (milliseconds each); :meth:`RunOutput.make_durable` fsyncs what
was written since its last call, and the runner calls it before every
checkpoint and at the end (:mod:`breakdem.output.atomic`).
"""

from __future__ import annotations

import pathlib

from breakdem.output import tables, vtk
from breakdem.output.atomic import make_durable
from breakdem.output.pvd import PvdCollection
from breakdem.output.run_info import write_run_json

# tables written with each VTK snapshot (cut at the last scheduled snapshot on resume)
SNAPSHOT_TABLES = ("energy", "size_distribution", "mass")
# the runner's: a series' .pvd rewritten at most this often [s of wall clock] while snapshots
# come, and whenever the output is flushed (before each checkpoint, at the end, on a failure)
PVD_REWRITE_INTERVAL_S = 1.0
TABLES = SNAPSHOT_TABLES + ("striker", "breakage_events")
FEED_OUTCOMES = "feed_outcomes.csv"   # rewritten whole at every checkpoint and at the end
CAMPAIGN_TESTS = "tests.csv"            # a campaign's, likewise
CAMPAIGN_PRODUCTS = "campaign_products.csv"
TEST_PRODUCTS = "test_products.csv"
TEST_PRODUCTS_FIRST_IMPACT = "test_products_first_impact.csv"   # with repeated impacts


class RunOutput:
    """Writes the output of one run into ``directory``.

    ``resume_time``: reopen an interrupted run's folder, keeping everything
    up to that simulated time and dropping what came later.
    ``snapshot_resume_time`` (≤ ``resume_time``; default ``resume_time``):
    the cut for what is written with each snapshot (the VTK series and the
    energy and size-distribution tables): the time of the last *scheduled*
    snapshot before the checkpoint, so that the extra snapshot an
    interrupted run writes when it stops is dropped and the resumed output
    equals an uninterrupted run's.
    """

    def __init__(self, directory, *, sieves_m=(), resume_time: float | None = None,
                 snapshot_resume_time: float | None = None, vtk_enabled: bool = True,
                 pvd_rewrite_interval_s: float = 0.0):
        self.directory = pathlib.Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.vtk_enabled = vtk_enabled
        self.pvd_rewrite_interval_s = pvd_rewrite_interval_s
        self.resume_time = resume_time
        self.snapshot_resume_time = resume_time if snapshot_resume_time is None else snapshot_resume_time
        self.sieves_m = tuple(sieves_m)
        self._series: dict[str, PvdCollection] = {}
        self._last_written: dict[str, tuple] = {}   # series -> (mesh, path) of its last file
        self._tables: dict[str, tables.CsvTable] = {}
        self._not_durable: set[pathlib.Path] = set()   # written since the last make_durable
        if resume_time is None:
            for stale in self.directory.glob("*.pvd"):
                stale.unlink()   # a fresh run in a used folder starts new series
        else:
            self._cut_back()
        self.snapshot_count = 0

    def _cut_back(self) -> None:
        """On resume, cut every table and series of the folder back now, not when it is first
        written again: one the resumed run writes no more (or writes with other columns, e.g. an
        energy term that appeared later) keeps its own header and no rows after the cut."""
        for name in TABLES:
            path = self.directory / f"{name}.csv"
            if path.is_file():
                header = tables.read_header(path)
                if header:
                    self._table(name, header)
        for path in sorted(self.directory.glob("*.pvd")):
            self._collection(path.stem)

    # -- VTK -----------------------------------------------------------------
    def _collection(self, series: str) -> PvdCollection:
        if series not in self._series:
            collection = PvdCollection(self.directory / f"{series}.pvd", durable=False,
                                       rewrite_interval_s=self.pvd_rewrite_interval_s)
            self._not_durable.add(collection.path)
            if self.resume_time is not None:
                collection.truncate_after(self.snapshot_resume_time)
                self._resume_series(series, collection)
            self._series[series] = collection
        return self._series[series]

    def _resume_series(self, series: str, collection: PvdCollection) -> None:
        """After the cut: remove the series' files no entry lists (written after the cut), and take
        up its last file as the one a next equal snapshot reuses."""
        listed = {name for _, name in collection.entries}
        for path in (self.directory / series).glob(f"{series}_*.vtu"):
            if path.relative_to(self.directory).as_posix() not in listed:
                path.unlink()
        if collection.entries:
            path = self.directory / collection.entries[-1][1]
            self._last_written[series] = (vtk.read_vtu(path), path)

    def _write_series(self, series: str, time: float, mesh) -> pathlib.Path:
        collection = self._collection(series)
        last = self._last_written.get(series)
        if last is not None and vtk.same_mesh(last[0], mesh):
            path = last[1]
        else:
            # numbered by the entry that first lists it: numbers grow, and a resumed run names
            # its files as the uninterrupted run did
            path = self.directory / series / f"{series}_{len(collection.entries):06d}.vtu"
            vtk.write_vtu(path, mesh, durable=False)
            self._not_durable.add(path)
            self._last_written[series] = (mesh, path)
        collection.add(time, path)
        return path

    def snapshot(self, time: float, particles: dict, surfaces: dict | None = None) -> None:
        """Write one snapshot: the particles and each surface series (``{"walls": [Surface]}``)."""
        if not self.vtk_enabled:
            return
        self._write_series("particles", time, vtk.particle_mesh(particles))
        for series, items in (surfaces or {}).items():
            if items:
                self._write_series(series, time, vtk.surfaces_mesh(items))
        self.snapshot_count += 1

    # -- tables --------------------------------------------------------------
    def _table(self, name: str, columns) -> tables.CsvTable:
        if name not in self._tables:
            cut = self.snapshot_resume_time if name in SNAPSHOT_TABLES else self.resume_time
            self._tables[name] = tables.CsvTable.open(self.directory / f"{name}.csv", columns,
                                                      resume_time=cut, durable=False)
        self._not_durable.add(self._tables[name].path)
        return self._tables[name]

    def record_striker(self, time: float, position_z: float, velocity_z: float, force_z: float) -> None:
        self._table("striker", tables.STRIKER_COLUMNS).append(
            [[time, float(position_z), float(velocity_z), float(force_z)]])

    def record_energy(self, time: float, energy: dict) -> None:
        """One row of energies [J]; the columns are fixed by the first row (``<name>_J``)."""
        names = sorted(energy)
        table = self._table("energy", ("time_s",) + tuple(f"{n}_J" for n in names))
        table.append([[time] + [float(energy.get(c[:-2], float("nan"))) for c in table.columns[1:]]])

    def record_mass(self, time: float, resolved_kg: float, body_fines_kg: float = 0.0,
                    surface_fines_kg: float = 0.0) -> None:
        """One row of the mass balance [kg]: resolved particles, unresolved fines of body breakage
        (Eqs. 16-18 below the resolved size) and of surface breakage (Eq. 15), and their sum."""
        import math

        total = math.fsum([resolved_kg, body_fines_kg, surface_fines_kg])
        self._table("mass", tables.MASS_COLUMNS).append(
            [[time, float(resolved_kg), float(body_fines_kg), float(surface_fines_kg), total]])

    def record_size_distribution(self, time: float, diameters_m, masses_kg, fines=None) -> None:
        """One row of the product size distribution (cumulative mass fraction passing each sieve)."""
        if not self.sieves_m:
            return
        table = self._table("size_distribution", tables.sieve_columns(self.sieves_m))
        table.append([[time] + tables.passing_fractions(diameters_m, masses_kg, self.sieves_m, fines)])

    def record_events(self, rows) -> None:
        """Append breakage events (dicts with the keys of tables.EVENT_COLUMNS)."""
        self._table("breakage_events", tables.EVENT_COLUMNS).append(rows)

    def write_feed_outcomes(self, rows) -> None:
        """``feed_outcomes.csv``, whole (dicts with the keys of tables.OUTCOME_COLUMNS): one row per
        feed particle, broken or not, as it stands now."""
        tables.write_whole(self.directory / FEED_OUTCOMES, tables.OUTCOME_COLUMNS, rows)

    def write_campaign(self, tests, products, sieves_m, test_passing) -> None:
        """A campaign's tables, whole: ``tests.csv`` (dicts with the keys of tables.TEST_COLUMNS),
        ``campaign_products.csv`` (tables.PRODUCT_COLUMNS and ``passing``, the fraction passing
        each of ``sieves_m``) and ``test_products.csv`` (test, then each test's own product
        passing each sieve: ``test_passing`` (tests, sieves))."""
        tables.write_whole(self.directory / CAMPAIGN_TESTS, tables.TEST_COLUMNS, tests)
        sieve_names = tables.sieve_columns(sieves_m)[1:]
        rows = [{c: row[c] for c in tables.PRODUCT_COLUMNS} | dict(zip(sieve_names, row["passing"]))
                for row in products]
        tables.write_whole(self.directory / CAMPAIGN_PRODUCTS, tables.PRODUCT_COLUMNS + sieve_names, rows)
        self.write_test_products(sieves_m, test_passing)

    def write_test_products(self, sieves_m, test_passing, first_impact=False) -> None:
        """``test_products.csv`` (or, ``first_impact``, ``test_products_first_impact.csv``: as the
        tests stood when the first impact of a repeated-impact campaign ended): test, then each
        test's own product passing each of ``sieves_m`` (``test_passing`` (tests, sieves))."""
        sieve_names = tables.sieve_columns(sieves_m)[1:]
        rows = [{"test": c} | dict(zip(sieve_names, passing)) for c, passing in enumerate(test_passing)]
        name = TEST_PRODUCTS_FIRST_IMPACT if first_impact else TEST_PRODUCTS
        tables.write_whole(self.directory / name, ("test",) + sieve_names, rows)

    def flush(self) -> None:
        """Rewrite every ``.pvd`` that has entries its file does not list yet."""
        for collection in self._series.values():
            collection.flush()

    def make_durable(self) -> None:
        """Flush, then fsync every file written since the last call (the tables and ``.pvd`` files
        always count: they are appended to and rewritten), and the folders of their renames."""
        self.flush()
        make_durable(self._not_durable)
        self._not_durable = {t.path for t in self._tables.values()} | {c.path for c in self._series.values()}

    def ensure_tables(self) -> None:
        """Create the event log even when no event happened (an empty log is a result too)."""
        self._table("breakage_events", tables.EVENT_COLUMNS)

    def write_run_json(self, record: dict) -> None:
        write_run_json(self.directory / "run.json", record)
