"""The experiment's CSV rules: one cell format, and files of older versions read under today's names."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fearfield_skrl.experiment.csv_tables import cell_text, columns_csv_text, csv_text, read_columns
from fearfield_skrl.experiment.diagnostics.store import npz_bytes, read_arrays


def test_cells_round_trip_floats_and_write_none_empty():
    assert [cell_text(v) for v in (None, 0.1, 1e-17, 3, True, [1, 2], {"a": 1})] == [
        "",
        "0.1",
        "1e-17",
        "3",
        "True",
        "[1,2]",
        '{"a":1}',
    ]
    assert float(cell_text(0.1 + 0.2)) == 0.1 + 0.2


def test_rows_and_columns_write_the_same_text():
    header = ("a", "b")
    assert columns_csv_text(header, {"a": [1, None], "b": [0.5, 2]}) == csv_text(header, [{"a": 1, "b": 0.5}, {"b": 2}])


CELLS = st.one_of(
    st.none(), st.booleans(), st.integers(), st.floats(allow_nan=False), st.text(max_size=5),
    st.lists(st.integers(), max_size=2),
)  # fmt: skip
COLUMN_KINDS = st.sampled_from([st.integers(), st.floats(allow_nan=False), st.booleans(), st.text(max_size=5), CELLS])


@given(st.integers(0, 6).flatmap(lambda n: st.lists(COLUMN_KINDS.flatmap(lambda k: st.lists(k, min_size=n, max_size=n)),
                                                    min_size=1, max_size=4)))  # fmt: skip
def test_columns_of_one_kind_or_mixed_write_what_their_rows_write(columns):
    header = [f"c{k}" for k in range(len(columns))]
    rows = [dict(zip(header, row, strict=True)) for row in zip(*columns, strict=True)]
    assert columns_csv_text(header, dict(zip(header, columns, strict=True))) == csv_text(header, rows)


def test_an_old_holes_csv_and_trace_read_under_todays_column_names(tmp_path):
    old = tmp_path / "holes.csv"
    old.write_text("method,trial,state,predicted_tile,true_tile\nshield,0,14,13,12\n")
    columns = read_columns(old)
    assert columns["tile"] == ("14",) and columns["landed_tile"] == ("12",) and "state" not in columns
    npz = tmp_path / "diagnostics.npz"
    npz.write_bytes(npz_bytes({"shift0_excerpt_landed": np.arange(3), "shift0_band_predicted": np.arange(2)}))
    arrays = read_arrays(npz)
    assert sorted(arrays) == ["shift0_band_predicted_tile", "shift0_excerpt_landed_tile"]
