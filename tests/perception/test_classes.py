"""The visibility vocabulary: classes and reasons round trip, and the text the CSV writes."""

from __future__ import annotations

import numpy as np
import pytest

from skyfactor.perception import visibility
from skyfactor.perception.classes import (
    UnknownReason,
    Visibility,
    VisibilityMethod,
    class_labels,
    reason_text,
)


@pytest.mark.parametrize("cls", list(Visibility))
def test_visibility_round_trips(cls: Visibility) -> None:
    assert Visibility.from_label(cls.label) is cls
    assert Visibility.from_label(cls.label.upper()) is cls
    assert Visibility(int(cls)) is cls
    codes = np.array([cls], dtype=np.int8)
    assert Visibility(int(codes[0])) is cls
    assert class_labels(codes).tolist() == [cls.label]


def test_visibility_labels_are_the_architecture_names() -> None:
    assert [v.label for v in Visibility] == ["los", "nlos", "unknown", "foliage"]
    assert sorted(int(v) for v in Visibility) == [0, 1, 2, 3]
    assert visibility.Visibility is Visibility  # the classifier stores the same codes


def test_unknown_label_and_bad_codes_are_clear_errors() -> None:
    with pytest.raises(
        ValueError, match=r"unknown visibility class 'blocked'; choose from los, nlos, unknown, foliage"
    ):
        Visibility.from_label("blocked")
    with pytest.raises(ValueError, match=r"not a visibility code: \[7\]"):
        class_labels(np.array([0, 7], dtype=np.int8))


@pytest.mark.parametrize("reason", list(UnknownReason))
def test_reason_round_trips(reason: UnknownReason) -> None:
    assert UnknownReason(reason.value) is reason
    stored = np.array([reason.value], dtype=np.str_)  # how per-record arrays keep them
    assert UnknownReason(str(stored[0])) is reason
    if reason is UnknownReason.NONE:
        assert reason_text(reason, "ignored") == ""
    else:
        assert reason_text(reason) == reason.value
        assert reason_text(reason, "15 deg") == f"{reason.value} (15 deg)"
        assert reason_text(reason.value, "x") == f"{reason.value} (x)"


def test_reason_values_are_distinct() -> None:
    values = [r.value for r in UnknownReason]
    assert len(set(values)) == len(values)
    assert reason_text(UnknownReason.BELOW_MASK, "15 deg") == "below elevation mask (15 deg)"


@pytest.mark.parametrize("method", list(VisibilityMethod))
def test_visibility_method_round_trips(method: VisibilityMethod) -> None:
    assert VisibilityMethod(method.value) is method
    assert visibility.VisibilityMethod is VisibilityMethod
