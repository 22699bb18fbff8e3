"""rowlib/crop.py: the crop's sowing geometry and plant size."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rowlib import Crop

_NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.0, 2.0),
                    st.integers(-10, 10), st.booleans(), st.none(), st.text(max_size=3))


@settings(max_examples=400, deadline=None)
@given(name=st.one_of(st.text(max_size=5), _NUMBER), row_spacing_m=_NUMBER, plant_spacing_m=_NUMBER,
       plant_height_m=_NUMBER, plant_width_m=_NUMBER)
def test_random_values_give_a_crop_or_a_value_error(name, row_spacing_m, plant_spacing_m, plant_height_m,
                                                   plant_width_m):
    try:
        crop = Crop(name, row_spacing_m, plant_spacing_m, plant_height_m, plant_width_m)
    except ValueError:
        return
    assert 0 < crop.plant_width_m < crop.row_spacing_m and crop.plant_height_m > 0
    assert 0.0 <= float(crop.distance_to_rows_m(0.1)) <= crop.row_spacing_m / 2


@pytest.mark.parametrize("field", ["row_spacing_m", "plant_spacing_m", "plant_height_m", "plant_width_m"])
@pytest.mark.parametrize("value", ["0.5", None, True])
def test_a_length_that_is_not_a_number_is_a_value_error_naming_it(field, value):
    # a TypeError before (check_finite): now also a ValueError, what the command line catches
    numbers = dict(row_spacing_m=0.75, plant_spacing_m=0.2, plant_height_m=0.5, plant_width_m=0.4)
    with pytest.raises(ValueError, match=field):
        Crop("maize", **(numbers | {field: value}))


def test_presets_are_valid_crops():
    assert Crop.by_name("maize") == Crop.maize() and Crop.by_name("soybean").row_spacing_m == 0.45
    assert np.allclose(Crop.maize().distance_to_rows_m([0.375, 0.0]), [0.0, 0.375])
