import numpy as np
import pytest

from esnsweep.studies.motor import arm


def test_ik_inverts_fk_on_the_figure_eight():
    g = arm.ArmGeometry()
    points, step = arm.figure_eight(arm.FigureEight(), 30)
    q, unreachable = arm.inverse_kinematics(points, g)
    assert not unreachable.any()
    np.testing.assert_allclose(arm.forward_kinematics(q, g.segment_lengths), points, atol=1e-10)
    # The fixed end orientation: the last segment's world angle is phi_e for every point.
    np.testing.assert_allclose(arm.wrap_angle(q.sum(axis=1)), g.end_orientation, atol=1e-12)


def test_constant_arc_length_sampling():
    dense = arm.dense_figure_eight(arm.FigureEight(), 20000)
    total = np.sum(np.linalg.norm(np.diff(np.vstack([dense, dense[:1]]), axis=0), axis=1))
    points, step = arm.figure_eight(arm.FigureEight(), 60)
    assert step == pytest.approx(total / 60, rel=1e-3)
    chords = np.linalg.norm(np.diff(np.vstack([points, points[:1]]), axis=0), axis=1)
    assert chords.max() / chords.min() < 1.05  # constant speed along the path


@pytest.mark.parametrize("scheme", arm.SCHEMES)
def test_teacher_shapes_and_periodicity(scheme):
    t = arm.make_teacher(scheme, "default", 30)
    assert t.loop.shape == (30, 2 if scheme.startswith("task") else 3)
    seq = t.sequence(95)
    np.testing.assert_array_equal(seq[30:60], seq[:30])
    assert np.all(np.isfinite(seq))


def test_codings():
    ta = arm.make_teacher("task_abs", "unity", 30)
    np.testing.assert_allclose(ta.loop.min(0), -1)
    np.testing.assert_allclose(ta.loop.max(0), 1)
    np.testing.assert_allclose(ta.decode(ta.loop), ta.points, atol=1e-12)
    tr = arm.make_teacher("task_rel", "unity", 30)
    np.testing.assert_allclose(np.linalg.norm(tr.loop, axis=1), 1.0)
    raw = arm.make_teacher("task_rel", "raw", 30)
    np.testing.assert_allclose(np.cumsum(raw.loop, 0)[-1], 0, atol=1e-9)  # closed loop
    jr = arm.make_teacher("joint_rel", "raw", 30)
    ja = arm.make_teacher("joint_abs", "raw", 30)
    np.testing.assert_allclose(np.cumsum(jr.loop[1:], 0) + ja.loop[0], ja.loop[1:], atol=1e-12)
    assert np.abs(arm.make_teacher("joint_rel", "unity", 30).loop).max() == pytest.approx(1.0)


def test_bad_scheme_message():
    with pytest.raises(ValueError, match="task.scheme='jointabs' is not one of"):
        arm.make_teacher("jointabs", "default", 30)
