import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssmr_mj.controllers.adaptation import ProjectedAdaptation

LO = [10.0, 1.8, -50.0]
HI = [30.0, 4.2, 50.0]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(*(st.floats(-1e6, 1e6, allow_nan=False) for _ in range(3))),
        min_size=1,
        max_size=40,
    ),
    st.floats(0.0, 100.0),
)
def test_projection_never_leaves_the_box(etas, gain):
    ad = ProjectedAdaptation([18.0, 2.12, 0.0], [gain] * 3, LO, HI)
    for eta in etas:
        est = ad.update(eta, 0.01)
        for value, lo, hi in zip(est, LO, HI, strict=True):
            assert lo <= value <= hi


def test_inside_the_box_it_is_the_euler_step_and_on_a_bound_it_stops():
    ad = ProjectedAdaptation([18.0, 2.12, 0.0], [1.0, 2.0, 46.0], LO, HI)
    ad.update([1.0, -0.5, 2.0], 0.01)
    np.testing.assert_allclose(ad.estimate, [18.01, 2.11, 0.92])
    assert ad.projected == [False, False, False]
    ad.update([0.0, 0.0, 1e6], 0.01)  # pushes d outward: clipped at 50
    assert ad.estimate[2] == 50.0 and ad.projected[2]
    ad.update([0.0, 0.0, 5.0], 0.01)  # (16): on the upper bound with an outward update: stays
    assert ad.estimate[2] == 50.0
    ad.update([0.0, 0.0, -1.0], 0.01)  # inward: leaves the bound
    assert ad.estimate[2] == pytest.approx(50.0 - 0.46)
    ad.reset()
    assert ad.estimate == [18.0, 2.12, 0.0]


def test_zero_gain_freezes_a_parameter_and_bad_initial_raises():
    ad = ProjectedAdaptation([18.0, 2.12, 0.0], [0.0, 0.0, 46.0], LO, HI)
    ad.update([1e9, -1e9, 0.0], 0.01)
    assert ad.estimate[:2] == [18.0, 2.12]
    with pytest.raises(ValueError):
        ProjectedAdaptation([40.0], [1.0], [10.0], [30.0])
