import numpy as np
import pytest

from objects.grasps import (
    N_ORIENT,
    Grasp,
    angle_diff,
    class_theta,
    is_correct,
    orientation_class,
    rect_iou,
    wrap_theta,
)


def test_identical_boxes_iou_one():
    g = (100, 80, 30, 40, 20)
    assert rect_iou(g, g) == pytest.approx(1.0, abs=1e-6)


def test_disjoint_boxes_iou_zero():
    assert rect_iou((0, 0, 0, 10, 10), (50, 50, 0, 10, 10)) == 0.0


def test_half_overlap():
    # two 10x10 squares shifted by 5 px: intersection 50, union 150
    assert rect_iou((0, 0, 0, 10, 10), (5, 0, 0, 10, 10)) == pytest.approx(1 / 3, abs=1e-4)


def test_contained_box():
    assert rect_iou((0, 0, 0, 10, 10), (0, 0, 0, 5, 5)) == pytest.approx(0.25, abs=1e-4)


def test_ninety_degree_rotation():
    # a 40x10 bar and the same bar turned 90 deg: the 10x10 centre is shared
    iou = rect_iou((0, 0, 0, 40, 10), (0, 0, 90, 40, 10))
    assert iou == pytest.approx(100 / (400 + 400 - 100), abs=1e-4)


def test_wrap_around_at_90():
    assert rect_iou((0, 0, -90, 40, 10), (0, 0, 89.9, 40, 10)) > 0.99
    assert angle_diff(-89.0, 89.0) == pytest.approx(2.0)
    assert angle_diff(0.0, 90.0) == pytest.approx(90.0)
    assert angle_diff(10.0, 190.0) == pytest.approx(0.0)
    assert wrap_theta(90.0) == -90.0
    assert Grasp(0, 0, 135.0, 10, 5).theta == pytest.approx(-45.0)


def test_correctness_rule():
    gt = [(50, 50, 0, 40, 20)]
    assert is_correct((52, 50, 20, 40, 20), gt)
    assert not is_correct((50, 50, 35, 40, 20), gt)  # angle 35 >= 30
    assert not is_correct((90, 50, 0, 40, 20), gt)  # IoU 0
    assert not is_correct((50, 50, 0, 40, 20), [])


def test_orientation_classes():
    assert orientation_class(-90.0) == 0
    assert orientation_class(89.999) == N_ORIENT - 1
    assert orientation_class(90.0) == 0  # wraps
    ks = np.arange(N_ORIENT)
    assert np.array_equal(orientation_class(class_theta(ks)), ks)
    assert class_theta(9) == pytest.approx(0.0)


def test_grasp_round_trip_and_validation():
    g = Grasp(1.5, 2.0, 10.0, 30.0, 12.0, 0.9)
    assert Grasp.from_dict(g.to_dict()) == g
    with pytest.raises(ValueError):
        Grasp(0, 0, 0, 0, 10)
