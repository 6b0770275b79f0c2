"""Test ordering for parallel runs (``pytest -n 2 --dist worksteal``, the README's command).

A test marked ``long`` (the μ regeneration: a full D-K synthesis, ~11 min on the
2-core CI machine) goes first, so one worker starts it at once while the other works
through the rest; under ``worksteal`` the idle worker then takes the remaining tests.
Serial runs are unaffected apart from the order.
"""

from __future__ import annotations


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: item.get_closest_marker("long") is None)  # stable sort
