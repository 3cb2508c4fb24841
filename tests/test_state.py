"""`OtherVehicles`: named read-only arrays that are the rows of one table."""

from __future__ import annotations

import copy
import pickle

import numpy as np

from rtaa.model.state import OtherVehicles

ROWS = [(100.0, 0.0, 20.0, 20.5, 0.0, 0), (130.0, 4.2, 18.0, 18.0, 0.1, 1)]


def test_the_named_arrays_are_read_only_rows_of_one_contiguous_table():
    others = OtherVehicles.from_rows(ROWS)
    table = others.table
    assert table is not None and table.shape == (5, 2) and table.flags.c_contiguous
    assert not table.flags.writeable
    for row, name in zip(table, ("x", "y", "vx", "speed", "heading"), strict=True):
        array = getattr(others, name)
        assert array.base is table and not array.flags.writeable
        np.testing.assert_array_equal(array, row)
    np.testing.assert_array_equal(table.T, np.array(ROWS)[:, :5])
    assert others.lane.dtype.kind == "i" and others.lane.tolist() == [0, 1]


def test_keyword_construction_builds_the_same_table():
    built = OtherVehicles(
        x=np.array([100.0, 130.0]), y=np.array([0.0, 4.2]), vx=np.array([20.0, 18.0]),
        speed=np.array([20.5, 18.0]), heading=np.array([0.0, 0.1]), lane=np.array([0, 1]),
    )
    assert built.table is not None
    np.testing.assert_array_equal(built.table, OtherVehicles.from_rows(ROWS).table)


def test_no_vehicles_make_an_empty_table():
    others = OtherVehicles.from_rows([])
    assert len(others) == 0 and others.table is not None and others.table.shape == (5, 0)


def test_arrays_of_different_lengths_make_no_table_but_stay_read_only():
    broken = OtherVehicles(
        x=np.array([150.0, 170.0]), y=np.array([0.0]), vx=np.ones(2), speed=np.ones(2),
        heading=np.zeros(2), lane=np.zeros(2, dtype=int),
    )
    assert broken.table is None and len(broken) == 2
    assert not broken.y.flags.writeable


def test_a_copy_or_an_unpickled_one_has_its_arrays_as_rows_of_its_own_table():
    others = OtherVehicles.from_rows(ROWS)
    for twin in (copy.deepcopy(others), pickle.loads(pickle.dumps(others))):
        assert twin.table is not None and twin.x.base is twin.table
        np.testing.assert_array_equal(twin.table, others.table)
