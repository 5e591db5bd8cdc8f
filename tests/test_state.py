"""The per-particle state: every array is listed (no attribute outside the list can be set), take() keeps all
of them aligned with the particles through a re-sort and a compaction, and carrier rows follow their
particles (-1 where the carrier is gone)."""

import numpy as np
import pytest

from dustsph import setups
from dustsph.dust import add_dust
from dustsph.simulation import Simulation
from dustsph.state import FIELDS, ROW_FIELDS, State


def test_unlisted_array_cannot_be_set():
    s = State(setups.make("box", ["n_x=4"]).particles)
    with pytest.raises(AttributeError):
        s.my_new_array = np.zeros(s.n)


def test_every_array_of_a_run_is_a_state_field():
    """After a block-step cycle of a disc with carried grains every field that a run uses is set, and the
    simulation holds no per-particle array outside the state (re-sorts and compactions reach them all)."""
    gas = setups.make("disc", ["N_gas=400", "R_in_au=5", "H_over_R=0.05", "seed=3"])
    sim = Simulation(add_dust(gas, "1um"), {"time_stepping": "block"})
    sim.advance(min(sim.timestep(), 0.3))
    n = sim.state.n
    unset = [f for f in FIELDS if getattr(sim.state, f) is None]
    assert not unset, unset  # a field nobody writes would be dead weight
    for name, value in vars(sim).items():
        if name in (
            "_rows_cache",
            "species_seen",
        ):  # np.arange(n) and an identity key, not per-particle state
            continue
        if isinstance(value, np.ndarray) and value.ndim and len(value) == n:
            pytest.fail(f"Simulation.{name} is a per-particle array outside the state")


def test_take_keeps_arrays_aligned_and_remaps_rows():
    p = setups.make("box", ["n_x=4"]).particles
    n = p.n
    s = State(p)
    s.cs = p.ids.astype(float) * 2.0
    s.acc = np.repeat(p.ids[:, None].astype(float), 3, axis=1)
    s.bins = p.ids * 10
    s.carrier_row = np.full(n, -1, np.int64)
    s.carrier_row[5] = 9  # particle 5 carried by particle 9
    s.carrier_row[6] = 2  # particle 6 carried by particle 2 (removed below)
    perm = np.random.default_rng(1).permutation(n)
    s.take(perm)
    assert s.generation == 1
    assert np.array_equal(s.cs, s.p.ids * 2.0) and np.array_equal(s.acc[:, 1], s.p.ids.astype(float))
    assert np.array_equal(s.bins, s.p.ids * 10)
    row5 = int(np.nonzero(s.p.ids == 5)[0][0])
    assert s.p.ids[s.carrier_row[row5]] == 9
    keep = np.nonzero(s.p.ids != 2)[0]
    s.take(keep)
    assert s.n == n - 1 and np.array_equal(s.cs, s.p.ids * 2.0)
    row5 = int(np.nonzero(s.p.ids == 5)[0][0])
    row6 = int(np.nonzero(s.p.ids == 6)[0][0])
    assert s.p.ids[s.carrier_row[row5]] == 9 and s.carrier_row[row6] == -1
    assert set(ROW_FIELDS) == {"carrier_row"}


def test_take_refuses_a_misaligned_array():
    s = State(setups.make("box", ["n_x=4"]).particles)
    s.cs = np.zeros(s.n - 1)
    with pytest.raises(RuntimeError, match="'cs' has"):
        s.take(np.arange(s.n))
