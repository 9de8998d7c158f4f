"""PriorDynamics: the augmented state of an order-N prior (histories follow poses; start-up growth)."""
import numpy as np

from fasttrack.body.model import DOF_INDEX, rest_pose
from fasttrack.models.model import MotionModel
from fasttrack.models.params import init_params
from fasttrack.motion.representation import Normalizer, step_to_invariant, to_invariant
from fasttrack.tracking.filters import take
from fasttrack.tracking.prior_dynamics import PriorDynamics


def model(order, K=1, seed=0):
    rng = np.random.default_rng(seed)
    p = init_params(K, 40, 8, order, rng)
    return MotionModel(p, normalizer=Normalizer(rng.normal(0, 0.1, 40), rng.uniform(0.5, 2.0, 40)))


def walk(T=5):
    x = np.repeat(rest_pose()[None], T, axis=0)
    x[:, DOF_INDEX["root_x"]] += 20.0 * np.arange(T)
    x[:, DOF_INDEX["root_yaw"]] = 0.1 * np.arange(T)
    return x


def test_history_is_the_normalised_invariant_of_the_kept_poses():
    m = model(3)
    dyn = PriorDynamics(m, np.zeros(40), gibbs_steps=2)
    x = walk(4)
    s = dyn.init(x, 5, np.random.default_rng(1))
    h = dyn.history(m, s["poses"], s["past"])
    inv = to_invariant(x)[::-1]                       # newest first: steps 3←2, 2←1, 1←0
    np.testing.assert_allclose(h[0], m.normalizer.encode(inv).reshape(-1), atol=1e-12)


def test_propagate_shifts_the_past_and_decodes_from_the_current_pose():
    m = model(2)
    dyn = PriorDynamics(m, np.zeros(40), gibbs_steps=3)
    rng = np.random.default_rng(2)
    s = dyn.init(walk(3), 4, rng)
    s2 = dyn.propagate(s, rng)
    np.testing.assert_array_equal(s2["past"][:, 0], s["poses"])
    np.testing.assert_array_equal(s2["past"][:, 1], s["past"][:, 0])
    # the step the model predicted, re-encoded, is what the next history will read
    z = m.normalizer.encode(step_to_invariant(s2["poses"], s["poses"]))
    h2 = dyn.history(m, s2["poses"], s2["past"])
    np.testing.assert_allclose(h2[:, :40], z, atol=1e-10)


def test_histories_follow_particles_through_resampling():
    m = model(2)
    dyn = PriorDynamics(m, np.full(40, 0.01), gibbs_steps=2)
    rng = np.random.default_rng(3)
    s = dyn.propagate(dyn.init(walk(3), 6, rng), rng)
    A = np.array([5, 5, 0, 2, 2, 2])
    r = take(s, A)
    for i, a in enumerate(A):
        np.testing.assert_array_equal(r["poses"][i], s["poses"][a])
        np.testing.assert_array_equal(r["past"][i], s["past"][a])


def test_short_history_uses_the_lower_order_model_until_grown():
    high, low = model(3, seed=4), model(1, seed=5)
    calls = []

    class Spy:
        def __init__(self, m, name):
            self.m, self.name = m, name
            self.order, self.normalizer, self.components = m.order, m.normalizer, m.components

        def predict(self, h, G, tau, rng):
            calls.append((self.name, h.shape[1]))
            return self.m.predict(h, G, tau, rng)

    dyn = PriorDynamics(Spy(high, "high"), np.zeros(40), gibbs_steps=1, lower=Spy(low, "low"))
    rng = np.random.default_rng(6)
    s = dyn.init(walk(2), 3, rng)                     # two true frames: one known velocity
    for _ in range(3):
        s = dyn.propagate(s, rng)
    assert calls == [("low", 40), ("low", 40), ("high", 120)]


def test_fallback_share_moves_its_particles_by_the_baseline():
    """share 0 draws nothing extra (identical to no fallback); share 1 is the Baseline exactly; in
    between, the picked particles are x_t + ε_b and the others are the prior's samples."""
    m = model(1, K=2)
    sb = np.full(40, 0.05)
    plain = PriorDynamics(m, np.full(40, 0.01), gibbs_steps=2)
    zero = PriorDynamics(m, np.full(40, 0.01), gibbs_steps=2, fallback_share=0.0, fallback_std=sb)
    s0 = plain.init(walk(3), 400, np.random.default_rng(0))
    a = plain.propagate(s0, np.random.default_rng(5))
    b = zero.propagate(s0, np.random.default_rng(5))
    np.testing.assert_array_equal(a["poses"], b["poses"])
    half = PriorDynamics(m, np.full(40, 0.01), gibbs_steps=2, fallback_share=0.3, fallback_std=sb)
    c = half.propagate(s0, np.random.default_rng(5))
    moved = ~np.all(c["poses"] == a["poses"], axis=1)
    assert 0.2 < moved.mean() < 0.4                        # about the share
    step = c["poses"][moved] - s0["poses"][moved]
    assert np.all(np.abs(step) < 6 * sb)                    # a Baseline step around x_t, not the prior's
    np.testing.assert_array_equal(c["component"][moved], s0["component"][moved])
    np.testing.assert_array_equal(c["past"], a["past"])
    one = PriorDynamics(m, np.full(40, 0.01), gibbs_steps=2, fallback_share=1.0, fallback_std=sb)
    d = one.propagate(s0, np.random.default_rng(5))
    assert np.all(np.abs(d["poses"] - s0["poses"]) < 6 * sb)


def test_fallback_share_is_checked():
    import pytest
    m = model(1)
    with pytest.raises(ValueError, match="fallback_share"):
        PriorDynamics(m, np.zeros(40), fallback_share=1.5, fallback_std=np.ones(40))
    with pytest.raises(ValueError, match="fallback_std"):
        PriorDynamics(m, np.zeros(40), fallback_share=0.5)


def test_tempered_share_predicts_its_particles_at_the_tempered_temperature():
    """share 0 is the plain prediction (nothing drawn); share 1 is the plain prediction at τ_r on the
    same numbers; in between, the tempered rows are exactly τ_r's prediction of those rows (the
    rows draw after the pick) and a CRBM ignores the option."""
    m = model(1, K=3)
    std = np.full(40, 0.01)
    s0 = PriorDynamics(m, std).init(walk(3), 300, np.random.default_rng(0))
    plain = PriorDynamics(m, std, gibbs_steps=3, tau=1.0)
    hot = PriorDynamics(m, std, gibbs_steps=3, tau=50.0)
    a = plain.propagate(s0, np.random.default_rng(5))
    b = PriorDynamics(m, std, gibbs_steps=3, tau=1.0, tempered_share=0.0).propagate(s0, np.random.default_rng(5))
    np.testing.assert_array_equal(a["poses"], b["poses"])
    h = plain.history(m, s0["poses"], s0["past"])
    half = PriorDynamics(m, std, gibbs_steps=3, tau=1.0, tempered_share=0.4, tempered_tau=50.0)
    rng = np.random.default_rng(7)
    z, comp = half.predict(m, h, rng)
    ref = np.random.default_rng(7)
    picked = ref.random(len(h)) < 0.4
    assert 0.3 < picked.mean() < 0.5
    z_cold, c_cold = m.predict(np.ascontiguousarray(h[~picked]), 3, 1.0, ref)
    z_hot, c_hot = m.predict(np.ascontiguousarray(h[picked]), 3, 50.0, ref)
    np.testing.assert_array_equal(z[~picked], z_cold)
    np.testing.assert_array_equal(z[picked], z_hot)
    np.testing.assert_array_equal(comp[picked], c_hot)
    np.testing.assert_array_equal(comp[~picked], c_cold)
    # every particle tempered: the τ_r prediction of all rows, after the (all-true) pick
    rng1 = np.random.default_rng(9)
    z1, _ = PriorDynamics(m, std, gibbs_steps=3, tau=1.0, tempered_share=1.0, tempered_tau=50.0).predict(m, h, rng1)
    ref1 = np.random.default_rng(9)
    ref1.random(len(h))
    np.testing.assert_array_equal(z1, hot.predict(m, h, ref1)[0])
    # a CRBM has nothing to switch: the option draws nothing and changes nothing
    crbm = model(1, K=1)
    c1 = PriorDynamics(crbm, std, gibbs_steps=3).propagate(s0, np.random.default_rng(5))
    c2 = PriorDynamics(crbm, std, gibbs_steps=3, tempered_share=0.5).propagate(s0, np.random.default_rng(5))
    np.testing.assert_array_equal(c1["poses"], c2["poses"])


def test_tempered_share_is_checked():
    import pytest
    m = model(1)
    with pytest.raises(ValueError, match="tempered_share"):
        PriorDynamics(m, np.zeros(40), tempered_share=-0.1)
    with pytest.raises(ValueError, match="tempered_tau"):
        PriorDynamics(m, np.zeros(40), tempered_tau=0.0)
