"""The record of one body-breakage event (a row of ``breakage_events.csv``)."""

from dataclasses import dataclass


@dataclass(frozen=True)
class BreakageEvent:
    """One body-breakage event (SI): time [s], parent id, diameter [m], mass [kg],
    eEk and E [J/kg], t10 (fraction, Eq. 21), progeny count, fines mass [kg],
    generation of the parent, material id, family t10 (the grid value used), and
    ``elastic_energy_released`` [J]: the elastic energy the parent's contacts stored when it
    was replaced (its fragments start unloaded, so this energy leaves the mechanical balance
    there: the energy the fracture consumed; a contact between two parents replaced at the
    same step counts half to each), and ``damage``, the parent's accumulated damage
    1 − Π(1 − D) before the event (Eqs. 11-12: its E is the sampled one times 1 − damage), and
    ``cell``, its isolation cell (the test of a campaign; its fragments stay in it)."""

    time: float
    particle_id: int
    diameter: float
    mass: float
    energy: float
    fracture_energy: float
    t10: float
    progeny: int
    fines_mass: float
    generation: int
    material: int
    t10_family: float
    parent_id: int = -1                          # the broken particle's own parent (−1: feed)
    progeny_ids: tuple = ()
    velocity: tuple = (0.0, 0.0, 0.0)            # parent's v and ω at replacement
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    kinetic_energy_before: float = 0.0           # [J] parent; after: fragments + fines at v
    kinetic_energy_after: float = 0.0
    elastic_energy_released: float = 0.0
    damage: float = 0.0
    cell: int = 0                                # the parent's isolation cell (a campaign's test)
