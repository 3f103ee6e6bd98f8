"""The tendons' elastic elements against their force laws (issue 12): MuJoCo's joint spring
force equals the tendon Jacobian transpose times the analytic tendon forces, written here."""

import itertools

import mujoco
import numpy as np
import pytest

from tendon_rl.algos.babbling import babbling_signal
from tendon_rl.envs.model import make_model, model_xml
from helpers import mj_rollout as rollout  # noqa: E402

SPEC_REST = [2.12713, 1.23408, 1.65515]  # the straight-leg lengths of the model spec, m
# A grid beyond the joint box (babbling pushes past the limits), where each tendon is
# both shorter and longer than its rest length.
POSES = list(itertools.product(np.linspace(-1.2, 1.4, 9), np.linspace(-2.0, 0.5, 9)))


def lengths_and_jacobian(m, d, q):
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    J = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
    return d.ten_length.copy(), J


def analytic_tension(kind, k, poly, x):
    """Tendon force along the tendon (negative pulls it shorter), from the issue's laws."""
    k = np.asarray(k, dtype=float)
    if kind == "two_way":
        return -k * x
    b, c = poly or (0.0, 0.0)
    stretch = np.maximum(x, 0.0)
    return -(k * stretch + b * stretch**2 + c * stretch**3)


@pytest.mark.parametrize("kind, k, poly", [
    ("two_way", [1000.0, 2000.0, 4000.0], None),
    ("two_way", 7000.0, None),
    ("tension_only", [1000.0, 2000.0, 4000.0], None),
    ("tension_only", [3000.0, 0.0, 7000.0], [5e4, 2e6]),
])
def test_joint_spring_force_is_jacobian_transpose_times_the_tendon_force_law(kind, k, poly):
    m = make_model("air", k, spring=kind, stiffness_poly=poly)
    d = mujoco.MjData(m)
    rest, _ = lengths_and_jacobian(m, d, [0.0, 0.0])
    np.testing.assert_allclose(rest, SPEC_REST, atol=1e-5)
    slack = taut = 0
    for q in POSES:
        L, J = lengths_and_jacobian(m, d, q)
        x = L - rest
        slack, taut = slack + (x < -1e-3).sum(), taut + (x > 1e-3).sum()
        expected = J.T @ analytic_tension(kind, k, poly, x)
        np.testing.assert_allclose(d.qfrc_spring, expected, rtol=1e-9, atol=1e-9)
    assert slack > 20 and taut > 20  # the grid really holds slack and stretched tendons


def test_a_tension_only_spring_is_the_two_way_spring_of_its_stretched_tendons_alone():
    """At every pose, MuJoCo's tension-only force equals its published two-way spring with
    K removed from the tendons shorter than their rest length."""
    k = np.array([3000.0, 5000.0, 8000.0])
    m1, m2 = make_model("air", k, spring="tension_only"), make_model("air", k)
    d1, d2 = mujoco.MjData(m1), mujoco.MjData(m2)
    some_slack = 0
    for q in POSES:
        L, _ = lengths_and_jacobian(m1, d1, q)
        stretched = L > np.array(SPEC_REST)
        m2.tendon_stiffness[:] = k * stretched
        lengths_and_jacobian(m2, d2, q)
        some_slack += not stretched.all()
        np.testing.assert_allclose(d1.qfrc_spring, d2.qfrc_spring, rtol=1e-12, atol=1e-9)
    assert some_slack > 20


def test_one_stiffness_is_three_equal_ones_and_the_default_is_the_paper_spring():
    for variant in ("air", "walk", "gantry"):
        assert model_xml(variant, 4000.0) == model_xml(variant, [4000.0] * 3, spring="two_way")
    assert "springlength" not in model_xml("air", 4000.0)  # MuJoCo's default rest length, as published


def test_tension_only_rest_lengths_are_the_straight_leg():
    for variant in ("air", "walk", "gantry"):
        m = make_model(variant, 1000.0, spring="tension_only")
        np.testing.assert_allclose(m.tendon_lengthspring[:, 0], 0.0)
        np.testing.assert_allclose(m.tendon_lengthspring[:, 1], SPEC_REST, atol=1e-5)
        np.testing.assert_array_equal(m.tendon_lengthspring[:, 1], make_model(variant).tendon_lengthspring[:, 1])


@pytest.mark.parametrize("integrator", ["Euler", "discrete"])
def test_every_kind_moves_alike_without_a_spring_and_apart_with_one(integrator):
    ctrl = babbling_signal(np.random.default_rng(3), 400)
    zero = [rollout(make_model("air", 0.0, spring=s, integrator=integrator), ctrl)
            for s in ("two_way", "tension_only")]
    np.testing.assert_array_equal(zero[0], zero[1])
    stiff = [rollout(make_model("air", 7000.0, spring=s, integrator=integrator), ctrl)
             for s in ("two_way", "tension_only")]
    assert np.abs(stiff[0][:, :2] - stiff[1][:, :2]).max() > 0.05


def test_per_tendon_stiffness_at_runtime_equals_compiled():
    ctrl = babbling_signal(np.random.default_rng(4), 400)
    k = [1000.0, 6000.0, 500.0]
    for spring, poly in (("two_way", None), ("tension_only", None), ("tension_only", [1e4, 1e5])):
        compiled = rollout(make_model("air", k, spring=spring, stiffness_poly=poly), ctrl)
        runtime = rollout(make_model("air", 0.0, spring=spring, stiffness_poly=poly), ctrl,
                          lambda m: m.tendon_stiffness.__setitem__(slice(None), k))
        np.testing.assert_array_equal(compiled, runtime)


@pytest.mark.parametrize("kwargs, message", [
    ({"stiffness": [1000, 2000]}, r"stiffness must be a number or three numbers \(T0, T1, T2\).*got 2 values"),
    ({"stiffness": [1000, -1, 2000]}, "stiffness must be a finite number >= 0"),
    ({"stiffness": [1000, float("nan"), 2000]}, "stiffness must be a finite number >= 0"),
    ({"spring": "one_way"}, "spring must be one of two_way, tension_only; got 'one_way'"),
    ({"spring": "tension_only", "stiffness_poly": [1.0]}, r"stiffness_poly must be two finite numbers >= 0 \[b, c\]"),
    ({"spring": "tension_only", "stiffness_poly": [1.0, -2.0]}, "stiffness_poly must be two finite numbers >= 0"),
    ({"spring": "tension_only", "stiffness_poly": [float("inf"), 0]}, "stiffness_poly must be two finite"),
    ({"spring": "tension_only", "stiffness_poly": 3.0}, "stiffness_poly must be two finite numbers"),
    ({"stiffness_poly": [1.0, 2.0]}, "stiffness_poly needs spring=tension_only"),
])
def test_bad_spring_parameters(kwargs, message):
    with pytest.raises(ValueError, match=message) as e:
        make_model("air", **{"stiffness": 1000.0, **kwargs})
    assert "\n" not in str(e.value)
