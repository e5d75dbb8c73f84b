"""Test set-up: Taichi starts once per session, on the CPU, so results are comparable."""

import pytest
from hypothesis import settings

import engine

# Kernels compile on first use, so an example's time says little; examples are
# not stored between runs (no .hypothesis folder in the working tree).
settings.register_profile("ember", deadline=None, database=None)
settings.register_profile("ember-long", deadline=None, database=None, max_examples=5000)  # --hypothesis-profile
settings.load_profile("ember")


def pytest_configure(config):
    engine.init("cpu")


@pytest.fixture
def alive():
    """Arrays of the living particles of a world, by attribute name."""

    def read(world, *names):
        mask = world.pool.live_mask()
        out = []
        for name in names:
            field = getattr(world.pool, name, None)
            if field is None:
                field = world.pool.custom[name]
            out.append(field.to_numpy()[mask])
        return out if len(out) > 1 else out[0]

    return read
