"""Steering-wheel torque (eq. 11) and the device signals."""
import pytest

from truckassist.feedback import FeedbackInputs, FeedbackParameters, SteeringFeedback


def test_torque_on_a_known_curve():
    # 40 t at 20 m/s on a 250 m radius: a_y = 1.6 m/s2, F = 64 kN, M_r = F r_w, M_v = M_r / (15 * 0.85)
    fb = SteeringFeedback()
    out = fb.outputs(fb.initial_state(), FeedbackInputs(u=20.0, omega=20.0 / 250.0))
    assert out.torque_wheel == pytest.approx(64000.0 * 0.506, rel=1e-12)
    assert out.torque_steering == pytest.approx(64000.0 * 0.506 / 12.75, rel=1e-12)
    # device: -2.2 N m at 2.5 m/s2, so -2.2 * 1.6 / 2.5 here
    assert out.torque_aligning_device == pytest.approx(-2.2 * 1.6 / 2.5, rel=1e-12)
    assert out.torque_device == out.torque_aligning_device and out.vibration == 0.0


def test_device_torque_saturates():
    fb = SteeringFeedback()
    out = fb.outputs(fb.initial_state(), FeedbackInputs(u=25.0, omega=0.3, i_p=1.0, assisted_wheel_angle=-3.0))
    assert out.torque_device == -2.2


def test_guidance_grows_with_inattention():
    fb = SteeringFeedback(FeedbackParameters(guidance_gain=1.0))
    values = [fb.outputs(fb.initial_state(), FeedbackInputs(i_p=i_p, assisted_wheel_angle=0.5,
                                                            driver_wheel_angle=0.2)).torque_guidance
              for i_p in (0.0, 0.5, 1.0)]
    assert values == pytest.approx([0.0, 0.15, 0.3])


def test_vibration_while_warning():
    fb = SteeringFeedback(FeedbackParameters(vibration_level=0.7))
    assert fb.outputs(fb.initial_state(), FeedbackInputs(warning=True)).vibration == 0.7


@pytest.mark.parametrize("omega, expected", [(0.3, -2.2), (-0.3, 2.2)], ids=["left", "right"])
def test_the_aligning_torque_saturates_both_ways_at_the_device_maximum(omega, expected):
    # 25 m/s at 0.3 rad/s is 7.5 m/s2, three times the full scale of 2.5 m/s2
    fb = SteeringFeedback(FeedbackParameters(guidance_gain=0.0))
    assert fb.outputs(fb.initial_state(), FeedbackInputs(u=25.0, omega=omega)).torque_aligning_device == expected


def test_an_inattention_index_beyond_one_guides_as_one():
    fb = SteeringFeedback(FeedbackParameters(guidance_gain=1.0))
    inputs = dict(assisted_wheel_angle=0.5, driver_wheel_angle=0.2)
    assert (fb.outputs(fb.initial_state(), FeedbackInputs(i_p=1.6, **inputs)).torque_guidance ==
            pytest.approx(0.3))
