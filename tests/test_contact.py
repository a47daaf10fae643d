"""Contact labelling, proximity contact maps and their metrics against plain references."""

import numpy as np
import pytest

from pchands_warp.physics import contact

RNG = np.random.default_rng(0)


def test_hysteresis_enter_leave_and_short_segments():
    enter = 0.03
    d = np.full((60, 2), 0.1)
    d[5:30, 0] = 0.025  # in contact
    d[30:40, 0] = 0.035  # inside the 1 cm exit band: stays in contact
    d[40:, 0] = 0.05  # leaves
    d[10:15, 1] = 0.01  # a 5-frame blip: dropped
    d[20:35, 1] = 0.02
    d[27, 1] = 0.045  # exceeds enter + 1 cm: splits into 7 + 7 frames, both dropped
    active = contact.label_contacts(d, enter)
    assert active[5:40, 0].all() and not active[:5, 0].any() and not active[40:, 0].any()
    assert not active[:, 1].any()
    np.testing.assert_array_equal(contact.label_contacts(d, [enter, enter], min_frames=5)[10:15, 1], True)


def test_proximity_matches_brute_force():
    a = RNG.uniform(0, 0.05, (400, 3))
    b = RNG.uniform(0, 0.05, (300, 3))
    d = contact.proximity_distance(a, b, radius=0.006)
    full = np.linalg.norm(a[:, None] - b[None], axis=-1).min(axis=1)
    near = full <= 0.006
    np.testing.assert_allclose(d[near], full[near], atol=1e-7)
    assert np.all(np.isinf(d[~near]))
    np.testing.assert_array_equal(contact.contact_map(a, b), full < contact.CONTACT_THRESHOLD)


def test_point_exactly_at_the_threshold_and_empty_sets():
    a = np.array([[0.0, 0, 0], [0.01, 0, 0]])
    b = np.array([[0.004, 0, 0]])
    np.testing.assert_allclose(contact.proximity_distance(a, b, 0.0041)[0], 0.004, atol=1e-7)
    assert contact.contact_map(np.zeros((0, 3)), b).shape == (0,)
    assert not contact.contact_map(a, np.zeros((0, 3))).any()


def test_accumulated_map_and_metrics():
    maps = RNG.random((5, 50)) < 0.2
    counts = contact.accumulated_contact(maps)
    np.testing.assert_array_equal(counts, np.cumsum(maps, axis=0)[-1])
    reference = counts > 0
    assert contact.iou_f1(reference, reference) == (1.0, 1.0)
    p = np.array([1, 1, 0, 0], bool)
    r = np.array([1, 0, 1, 0], bool)
    iou, f1 = contact.iou_f1(p, r)
    assert iou == pytest.approx(1 / 3) and f1 == pytest.approx(0.5)
    assert contact.contact_metrics([p, r], [r, r]) == {"miou": pytest.approx((1 / 3 + 1) / 2),
                                                       "f1": pytest.approx(0.75)}
    with pytest.raises(ValueError, match="predicted: expected shape"):
        contact.iou_f1(p[:3], r)
