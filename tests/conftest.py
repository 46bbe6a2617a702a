import numpy as np
import pytest

import rnsqp


def robots_with_partitions():
    """(robot, partition) pairs with base rows (end-link partitions are tested in test_endlink)."""
    out = []
    for name in rnsqp.list_robots():
        system = rnsqp.load(name)
        for pname, part in system.partitions.items():
            if part.base:
                out.append((name, pname))
    return out


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
