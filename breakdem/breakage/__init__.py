"""Body breakage in the DEM: replacing a broken sphere by a family of spherical progeny.

numpy only (no Taichi): these are the templates the engine copies into its
particle slots, and the oracle its replacement kernel is tested against.

- :mod:`~breakdem.breakage.progeny`: fragment sizes of one parent from the
  progeny distribution B(x; t10) (Tavares 2022, Eqs. 16-18), mass-exact with
  unresolved fines, and a measure of how well the family reproduces B;
- :mod:`~breakdem.breakage.placement`: fragment centres inside the parent and
  the sibling overlaps the engine must neutralise (read its docstring
  before wiring replacement into the engine);
- :mod:`~breakdem.breakage.kinematics`: fragment velocities from the parent's
  rigid-body motion, momentum and kinetic energy accounting;
- :mod:`~breakdem.breakage.family_table`: families prepared ahead on a grid of
  t10, in relative units, looked up and scaled per broken parent;
- :mod:`~breakdem.breakage.fines`: unresolved fines accumulated on a sieve
  series and merged with resolved particles into a product size distribution.
"""
