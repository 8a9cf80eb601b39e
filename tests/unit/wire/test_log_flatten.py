"""Flattening of log records for CSV export (pure)."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wire.log_reader import flatten

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(st.text("abc", min_size=1, max_size=3), inner, max_size=3)
    ),
    max_leaves=10,
)


@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.dictionaries(st.text("xyz", min_size=1, max_size=3), json_values, max_size=4))
def test_flattening_keeps_every_leaf_once(record) -> None:
    def leaves(v):
        if isinstance(v, dict):
            return [leaf for x in v.values() for leaf in leaves(x)]
        if isinstance(v, list):
            return [leaf for x in v for leaf in leaves(x)]
        return [v]

    flat = flatten(record)
    assert sorted(map(repr, flat.values())) == sorted(map(repr, leaves(record)))


def test_nested_fields_get_dotted_names_and_list_indices() -> None:
    assert flatten({"a": {"b": 1}, "m": [4, 5]}) == {"a.b": 1, "m.0": 4, "m.1": 5}
