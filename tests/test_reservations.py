"""ReservationTable: cell, edge and park reservations, swaps, release, readable records.

Cell ids here are plain integers on an imaginary 1 x 10 strip (``cell_of``
maps id ``i`` to ``(0, i)``); the expected answers are read off the
reservations written in each test, not computed by the table.
"""

from __future__ import annotations

import pytest

from planners.reservations import EdgeReservation, Parking, Reservation, ReservationTable


def cell_of(i: int) -> tuple[int, int]:
    return (0, i)


def table_with_paths() -> ReservationTable:
    """Robot 0: 3 -> 4, waits at 4, parked there for ever from t=2.
    Robot 1: waits at 7, moves to 8 at t=2, parked there until t=5."""
    table = ReservationTable(n_cells=10)
    table.reserve_path(0, [3, 4, 4], t0=0, park=True)
    table.reserve_path(1, [7, 7, 8], t0=0, park=True, until=5)
    return table


# -------------------------------------------------------------- cells
def test_cell_reservation_holds_one_cell_at_one_step():
    table = ReservationTable(n_cells=10)
    table.reserve_cell(2, cell=6, t=3)
    assert table.holder(6, 3) == 2
    assert [table.holder(6, t) for t in (2, 4)] == [None, None]
    assert table.holder(5, 3) is None
    assert table.cell_free(6, 3, robot=2) and not table.cell_free(6, 3, robot=1)
    assert not table.cell_free(6, 3)  # nobody in particular: held
    assert table.parked_at(6) is None


# (cell, t, robot) -> holder / free, for the two paths of table_with_paths()
@pytest.mark.parametrize(
    "cell, t, holder",
    [
        (3, 0, 0),
        (3, 1, None),  # robot 0 has left
        (4, 0, None),
        (4, 1, 0),
        (4, 2, 0),
        (4, 3, 0),  # parked for ever: held after its path ends
        (4, 10**6, 0),
        (7, 0, 1),
        (7, 1, 1),  # a wait holds the cell
        (7, 2, None),
        (8, 1, None),
        (8, 2, 1),
        (8, 5, 1),  # parked up to and including until=5
        (8, 6, None),
        (5, 0, None),
    ],
)
def test_holders_along_paths(cell, t, holder):
    table = table_with_paths()
    assert table.holder(cell, t) == holder
    assert table.cell_free(cell, t, robot=2) == (holder is None)
    if holder is not None:
        assert table.cell_free(cell, t, robot=holder)


# ------------------------------------------------------------- moves
# (cell, to, t, robot, free?) against robot 0's move 3 -> 4 between t=0 and t=1 and its park at 4
@pytest.mark.parametrize(
    "cell, to, t, robot, free",
    [
        (4, 3, 0, 1, False),  # the swap with robot 0: rejected although 3 is free at t=1
        (4, 3, 0, 0, True),  # robot 0's own edge does not block robot 0
        (2, 3, 0, 1, True),  # following robot 0 into the cell it leaves
        (5, 4, 0, 1, False),  # into the cell robot 0 enters
        (3, 3, 0, 1, True),  # a wait is a move to the same cell: only t+1 counts (robot 0 left 3 by then)
        (4, 4, 0, 1, False),  # waiting at 4 at t+1: robot 0 is there
        (4, 3, 1, 1, True),  # the edge is reserved between t=0 and t=1 only
        (5, 4, 6, 1, False),  # 4 is parked for ever
        (7, 8, 5, 2, True),  # robot 1's park at 8 ends at t=5: free at t=6
        (7, 8, 4, 2, False),
        (8, 7, 1, 2, False),  # robot 1 moves 7 -> 8 between t=1 and t=2: swap
        (8, 7, 0, 2, False),  # robot 1 holds 7 at t=1
    ],
)
def test_move_free(cell, to, t, robot, free):
    assert table_with_paths().move_free(cell, to, t, robot=robot) is free


def test_edge_reservation_alone_blocks_only_the_opposite_move():
    table = ReservationTable(n_cells=10)
    table.reserve_edge(0, cell=1, to=2, t=4)
    assert not table.move_free(2, 1, 4, robot=1)  # the swap
    assert table.move_free(2, 1, 4, robot=0)
    assert table.move_free(2, 1, 3, robot=1) and table.move_free(2, 1, 5, robot=1)  # other steps
    assert table.move_free(1, 2, 4, robot=1)  # the same direction: cells are not reserved by an edge
    assert table.holder(1, 4) is None and table.holder(2, 5) is None


# ------------------------------------------------------------- parking
@pytest.mark.parametrize(
    "until, held_at, free_at",
    [
        (None, [5, 6, 100, 10**9], [0, 4]),
        (5, [5], [4, 6, 100]),
        (8, [5, 6, 8], [4, 9]),
    ],
)
def test_parked_cell(until, held_at, free_at):
    table = ReservationTable(n_cells=10)
    table.park(3, cell=2, t=5, until=until)
    assert table.parked_at(2) == 3
    assert [table.holder(2, t) for t in held_at] == [3] * len(held_at)
    assert [table.holder(2, t) for t in free_at] == [None] * len(free_at)
    if until is None:
        assert table.last_held(2) >= 10**15  # "a very large number"
    else:
        assert table.last_held(2) == until
    assert table.last_held(2, robot=3) == -1


def test_park_for_ever_is_held_for_ever_by_last_held():
    table = ReservationTable(n_cells=10)
    table.park(0, cell=2, t=5)
    assert table.last_held(2) >= 10**15  # "a very large number"
    assert table.last_held(2, robot=1) >= 10**15


def test_reserve_path_parks_its_last_cell():
    table = ReservationTable(n_cells=10)
    table.reserve_path(0, [1, 2, 3], t0=4, park=True)
    assert table.parked_at(3) == 0 and table.holder(3, 6) == 0 and table.holder(3, 100) == 0
    table.reserve_path(1, [5, 6], t0=0)  # no park
    assert table.parked_at(6) is None and table.holder(6, 2) is None
    table.reserve_path(2, [], park=True)  # an empty path reserves nothing
    assert table.records(cell_of) == [r for r in table.records(cell_of) if r.robot != 2]


# ------------------------------------------------------------- release
@pytest.mark.parametrize("robot", [0, 1])
def test_release_frees_everything_of_that_robot_and_nothing_else(robot):
    table = table_with_paths()
    table.reserve_cell(2, cell=9, t=1)
    before = table.records(cell_of)
    assert {r.robot for r in before} == {0, 1, 2}
    table.release(robot)
    assert table.records(cell_of) == [r for r in before if r.robot != robot]
    # and every read agrees
    for r in before:
        if isinstance(r, Reservation):
            expected = None if r.robot == robot else r.robot
            assert table.holder(r.cell[1], r.t) == expected, r
    assert table.parked_at(4) == (None if robot == 0 else 0)
    assert table.parked_at(8) == (None if robot == 1 else 1)
    assert table.move_free(4, 3, 0, robot=5) == (robot == 0)  # robot 0's edge 3 -> 4
    assert table.last_held(4) == -1 if robot == 0 else table.last_held(4) >= 10**15
    assert table.last_held(7) == (-1 if robot == 1 else 1)
    table.release(robot)  # twice: nothing left to free
    table.release(42)  # a robot that never reserved anything
    assert table.records(cell_of) == [r for r in before if r.robot != robot]


def test_release_then_reserve_again():
    table = table_with_paths()
    table.release(0)
    table.reserve_path(0, [5, 4], t0=1, park=True)
    assert table.holder(3, 0) is None and table.holder(5, 1) == 0 and table.holder(4, 2) == 0
    assert table.parked_at(4) == 0 and table.last_held(4, robot=1) >= 10**15


def test_clear():
    table = table_with_paths()
    table.clear()
    assert table.records(cell_of) == []
    assert table.holder(3, 0) is None and table.last_held(4) == -1 and table.move_free(4, 3, 0)


# ----------------------------------------------------------- last_held
@pytest.mark.parametrize(
    "cell, robot, last",
    [
        (3, -1, 0),  # robot 0 at t=0
        (3, 0, -1),  # robot 0 itself does not count
        (7, -1, 1),
        (7, 1, -1),
        (8, -1, 5),  # robot 1 parked up to t=5
        (8, 1, -1),
        (8, 0, 5),
        (9, -1, -1),  # never held
    ],
)
def test_last_held(cell, robot, last):
    assert table_with_paths().last_held(cell, robot=robot) == last


def test_last_held_counts_cells_of_several_robots():
    table = ReservationTable(n_cells=10)
    table.reserve_cell(0, 5, 3)
    table.reserve_cell(1, 5, 9)
    table.reserve_cell(2, 5, 6)
    assert [table.last_held(5, robot=r) for r in (-1, 0, 1, 2)] == [9, 9, 6, 9]
    table.release(1)
    assert [table.last_held(5, robot=r) for r in (-1, 0, 2)] == [6, 6, 3]


# ------------------------------------------------------------- records
def test_records_are_readable_values_sorted_by_time_then_cell():
    records = table_with_paths().records(cell_of)
    assert records == [
        Reservation(t=0, cell=(0, 3), robot=0),
        EdgeReservation(t=0, cell=(0, 3), to=(0, 4), robot=0),
        Reservation(t=0, cell=(0, 7), robot=1),
        Reservation(t=1, cell=(0, 4), robot=0),
        Reservation(t=1, cell=(0, 7), robot=1),
        EdgeReservation(t=1, cell=(0, 7), to=(0, 8), robot=1),
        Reservation(t=2, cell=(0, 4), robot=0),
        Parking(t=2, cell=(0, 4), robot=0, until=None),
        Reservation(t=2, cell=(0, 8), robot=1),
        Parking(t=2, cell=(0, 8), robot=1, until=5),
    ]
    assert repr(records[1]) == "EdgeReservation(t=0, cell=(0, 3), to=(0, 4), robot=0)"
    assert repr(records[7]) == "Parking(t=2, cell=(0, 4), robot=0, until=None)"
    assert repr(records[9]) == "Parking(t=2, cell=(0, 8), robot=1, until=5)"
    with pytest.raises(AttributeError):
        records[0].t = 1  # frozen values


def test_records_use_the_given_cell_names():
    table = ReservationTable(n_cells=6)  # a 2 x 3 grid, ids row-major
    table.reserve_path(0, [4, 1], t0=7)
    assert table.records(lambda i: divmod(i, 3)) == [
        Reservation(t=7, cell=(1, 1), robot=0),
        EdgeReservation(t=7, cell=(1, 1), to=(0, 1), robot=0),
        Reservation(t=8, cell=(0, 1), robot=0),
    ]


# --------------------------------------------------------- known bugs

def test_two_bounded_parks_on_one_cell_both_hold():
    table = ReservationTable(n_cells=10)
    table.park(0, cell=5, t=3, until=6)  # robot 0 at the end of its window, t=3..6
    table.park(1, cell=5, t=10)  # robot 1 parks there for ever from t=10
    assert table.holder(5, 4) == 0
    assert table.holder(5, 12) == 1



def test_last_held_after_a_bounded_park_sees_later_cells():
    table = ReservationTable(n_cells=10)
    table.park(0, cell=5, t=3, until=6)
    table.reserve_cell(1, 5, 20)  # robot 1 passes cell 5 at t=20, after robot 0's park
    assert table.last_held(5) == 20
