"""The lost impulse of a coil found late is given back through the coils left (pure)."""

from __future__ import annotations

import numpy as np
import pytest

from positioner_control.control.lost_impulse import LostImpulse
from positioner_control.errors import ConfigError
from positioner_description import coil_wrench_matrix, load_stage

WRENCH = coil_wrench_matrix(load_stage())


@pytest.mark.parametrize('coil', [2, 4, 6])
def test_the_impulse_lost_is_given_back_by_the_other_coils_in_the_give_back_time(
    coil: int,
) -> None:
    give_back = LostImpulse(WRENCH, 1e-3, lost_s=0.011, give_back_s=0.003)
    excluded = np.arange(8) == coil
    assert give_back.start(coil, 0.055, excluded, onset_s=0.008)
    given = [give_back.next_currents() for _ in range(4)]
    assert given[3] is None and not give_back.active
    impulse = sum(WRENCH @ currents * 1e-3 for currents in given[:3] if currents is not None)
    np.testing.assert_allclose(impulse, WRENCH[:, coil] * 0.055 * 0.011, atol=1e-12)
    assert all(c is not None and c[coil] == 0.0 for c in given[:3])


def test_a_fault_that_showed_slowly_is_not_given_back() -> None:
    give_back = LostImpulse(WRENCH, 1e-3, max_onset_s=0.05)
    assert not give_back.start(2, 0.005, np.arange(8) == 2, onset_s=0.2)
    assert give_back.next_currents() is None


@pytest.mark.parametrize('name', ['dt_s', 'lost_s', 'give_back_s', 'max_onset_s'])
def test_a_bad_lost_impulse_setting_is_refused_with_its_name(name: str) -> None:
    values = {'dt_s': 1e-3, 'lost_s': 0.011, 'give_back_s': 0.003, 'max_onset_s': 0.05}
    values[name] = -1.0
    with pytest.raises(ConfigError, match=name):
        LostImpulse(WRENCH, **values)
