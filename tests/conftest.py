import numpy as np
import pytest

import ftdsc_blocks as fb


@pytest.fixture
def ex41_model():
    """Example 4.1's plant: Δf1 = x1² sin x1, bounded by x1²."""
    return fb.StrictFeedbackModel(
        uncertainty=[lambda x: x[0] ** 2 * np.sin(x[0]), None, None],
        bounds=[lambda x: x[0] ** 2, None, None],
    )


@pytest.fixture
def chain2():
    return fb.StrictFeedbackModel(order=2)
