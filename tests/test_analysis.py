"""Known-answer tests for l2m_jax.analysis and the Consumed Endurance model (l2m_jax.effort)."""

import numpy as np
import pytest
from scipy import stats as st

from l2m_jax import effort
from l2m_jax.analysis import dtw as adtw
from l2m_jax.analysis import effort_stats, fitts, stats, velocity

# ---------------------------------------------------------------- Fitts


def test_shannon_id_values():
    assert fitts.shannon_id(1.0, 1.0) == 1.0
    assert fitts.shannon_id(3.0, 1.0) == 2.0
    assert fitts.shannon_id(0.0, 5.0) == 0.0
    np.testing.assert_allclose(fitts.shannon_id([70.0, 70.0], [10.0, 14.0]), [3.0, np.log2(6.0)])
    with pytest.raises(ValueError):
        fitts.shannon_id(10.0, 0.0)


def _design(reps=200):
    widths = np.repeat(np.arange(4.0, 15.0, 2.0), reps)  # the paper's 4..14 mm buttons
    return 150.0, widths


def test_fitts_exact_recovery():
    d, w = _design(reps=3)
    a, b = 0.123, 0.0875
    mt = a + b * np.log2(d / w + 1)
    for on in ("means", "trials"):
        f = fitts.fit(mt, d, w, on=on)
        assert abs(f.a - a) < 1e-9 and abs(f.b - b) < 1e-9
        assert f.r2 == 1.0
    f = fitts.fit(mt, d, w)
    assert f.n == 6 and f.n_trials == 18 and f.on == "means"
    np.testing.assert_array_equal(f.count, 3)
    assert np.all(np.diff(f.id) > 0)  # sorted by ID: widest button first
    np.testing.assert_allclose(f.width, np.arange(14.0, 3.0, -2.0))
    np.testing.assert_allclose(f.mt_mean, a + b * f.id, atol=1e-12)
    np.testing.assert_allclose(f.mt_sd, 0.0, atol=1e-12)
    assert f.throughput == f.throughput_mean
    np.testing.assert_allclose(f.throughput_mean, np.mean(f.id / f.mt_mean))
    np.testing.assert_allclose(f.inverse_slope, 1 / b)
    np.testing.assert_allclose(f.predict(2.0), a + 2 * b)


def test_fitts_noisy_recovery():
    rng = np.random.default_rng(0)
    d, w = _design(reps=200)
    a, b = 0.2, 0.1
    mt = a + b * np.log2(d / w + 1) + rng.normal(0, 0.03, w.size)
    f = fitts.fit(mt, d, w)
    assert abs(f.a - a) < 0.01 and abs(f.b - b) < 0.004
    assert f.r2 > 0.96
    ft = fitts.fit(mt, d, w, on="trials")
    assert ft.r2 < f.r2  # trial scatter stays in the residuals
    assert abs(ft.b - f.b) < 1e-9  # balanced design: same line


def test_fitts_matches_scipy_linregress():
    rng = np.random.default_rng(1)
    d = np.repeat([100.0, 200.0], 30)
    w = np.tile(np.repeat([5.0, 10.0, 20.0], 10), 2)
    mt = 0.1 + 0.15 * np.log2(d / w + 1) + rng.normal(0, 0.05, d.size)
    f = fitts.fit(mt, d, w)
    ref = st.linregress(f.id, f.mt_mean)
    np.testing.assert_allclose([f.a, f.b, f.r2], [ref.intercept, ref.slope, ref.rvalue**2])
    assert f.n == 6


def test_fitts_errors():
    with pytest.raises(ValueError, match="two different IDs"):
        fitts.fit([0.5, 0.6], 10.0, 5.0)
    with pytest.raises(ValueError, match="NaN"):
        fitts.fit([0.5, np.nan], 10.0, [5.0, 2.0])


def test_effective_width():
    assert fitts.effective_width(1.0) == 4.133
    np.testing.assert_allclose(fitts.effective_width(2.0), 8.266)
    np.testing.assert_allclose(fitts.endpoint_sd([-1.0, 1.0]), np.sqrt(2.0))
    # bivariate: sqrt(sum of squared distances to the centroid / (n - 1))
    np.testing.assert_allclose(fitts.endpoint_sd([[0, 0], [2, 0], [0, 2], [2, 2]]), np.sqrt(8 / 3))
    rng = np.random.default_rng(2)
    d = 150.0
    w = np.repeat([4.0, 8.0, 12.0], 100)
    ends = rng.normal(0, 1, w.size) * w / 4.133  # endpoints spread exactly as nominal on average
    for c in (4.0, 8.0, 12.0):  # make each condition's SD exactly W / 4.133
        s = w == c
        ends[s] = (ends[s] - ends[s].mean()) / ends[s].std(ddof=1) * c / 4.133
    mt = 0.1 + 0.1 * np.log2(d / w + 1)
    fe = fitts.fit_effective(mt, d, w, ends)
    np.testing.assert_allclose(fe.width, [12.0, 8.0, 4.0])
    np.testing.assert_allclose([fe.a, fe.b, fe.r2], [0.1, 0.1, 1.0], atol=1e-9)


# ---------------------------------------------------------------- stats


def test_wilson_known_values():
    lo, hi = stats.binomial_ci(5, 100)
    assert abs(lo - 0.0215) < 5e-5 and abs(hi - 0.1118) < 5e-5
    for k, n in [(0, 10), (1, 10), (5, 100), (17, 200), (85, 200), (200, 200), (3, 7)]:
        for level in (0.9, 0.95, 0.99):
            ref = st.binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
            got = stats.binomial_ci(k, n, level)
            np.testing.assert_allclose(got, (ref.low, ref.high), atol=1e-12)
            ref = st.binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
            np.testing.assert_allclose(
                stats.binomial_ci(k, n, level, method="exact"), (ref.low, ref.high), atol=1e-12
            )
    assert stats.binomial_ci(0, 10)[0] == 0.0 and stats.binomial_ci(10, 10)[1] == 1.0
    with pytest.raises(ValueError):
        stats.binomial_ci(3, 0)
    with pytest.raises(ValueError):
        stats.binomial_ci(1, 10, method="wald")


def test_mean_ci_and_summarise():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    m = stats.mean_ci(x)
    half = st.t.ppf(0.975, 4) * np.std(x, ddof=1) / np.sqrt(5)
    np.testing.assert_allclose([m.mean, m.lo, m.hi, m.sd], [3.0, 3 - half, 3 + half, np.sqrt(2.5)])
    assert m.n == 5
    ref = st.t.interval(0.9, 4, loc=3.0, scale=st.sem(x))
    np.testing.assert_allclose(stats.mean_ci(x, 0.9)[1:3], ref)
    assert np.isnan(stats.mean_ci([2.0]).lo) and stats.mean_ci([2.0]).mean == 2.0
    s = stats.summarise(x)
    assert s == {"mean": 3.0, "sd": np.sqrt(2.5), "median": 3.0, "q25": 2.0, "q75": 4.0,
                 "min": 1.0, "max": 5.0, "n": 5}
    assert stats.summarise([])["n"] == 0
    with pytest.raises(ValueError, match="NaN"):
        stats.summarise([1.0, np.nan])
    assert stats.is_ordered({"a": 1, "b": 2, "c": 3}, "abc")
    assert not stats.is_ordered({"a": 1, "b": 2, "c": 2}, "abc")
    assert stats.is_ordered({"a": 3, "b": 2, "c": 1}, "abc", increasing=False)


# ---------------------------------------------------------------- velocity


def test_minimum_jerk_profile():
    D, T, n = 0.15, 0.4, 2001
    v = velocity.minimum_jerk_profile(D, T, n)
    assert np.argmax(v) == (n - 1) // 2
    np.testing.assert_allclose(v.max(), 1.875 * D / T, rtol=1e-12)
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-15)
    np.testing.assert_allclose(np.trapezoid(v, dx=T / (n - 1)), D, rtol=1e-10)
    # it is the derivative of the minimum-jerk position 10 tau^3 - 15 tau^4 + 6 tau^5
    tau = np.linspace(0, 1, n)
    x = D * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    np.testing.assert_allclose(velocity.speed(x, T / (n - 1))[1:-1], v[1:-1], atol=1e-5 * v.max())


def test_speed_central_differences():
    t = np.arange(0, 1.0001, 0.01)
    pos = np.stack([2 * t, -1 * t, 2 * t], axis=1)  # |v| = 3
    np.testing.assert_allclose(velocity.speed(pos, 0.01), 3.0)
    pos = np.stack([t**2, 0 * t, 0 * t], axis=1)  # central differences exact for a quadratic
    np.testing.assert_allclose(velocity.speed(pos, 0.01)[1:-1], 2 * t[1:-1], rtol=1e-9)


def test_time_normalise():
    y = np.array([0.0, 1.0, 4.0])
    np.testing.assert_allclose(velocity.time_normalise(y, 5), [0.0, 0.5, 1.0, 2.5, 4.0])
    assert velocity.time_normalise(np.zeros((7, 3)), 11).shape == (11, 3)
    v = velocity.minimum_jerk_profile(1.0, 1.0, 301)
    ref = velocity.minimum_jerk_profile(1.0, 1.0, 101)
    np.testing.assert_allclose(velocity.time_normalise(v), ref, atol=1e-4)


def test_similarity_to_minimum_jerk():
    dt, n = 0.002, 201
    v = velocity.minimum_jerk_profile(0.12, dt * (n - 1), n)
    s = velocity.similarity_to_minimum_jerk(v, dt)
    np.testing.assert_allclose(s.corr, 1.0, atol=1e-12)
    assert s.nrmse < 1e-6  # only the trapezoidal path length differs (O(dt^4))
    assert s.peak_time_fraction == 0.5
    np.testing.assert_allclose([s.peak_ratio, s.peak_to_mean], [1.0, 1.875], rtol=1e-6)
    np.testing.assert_allclose([s.amplitude, s.duration], [0.12, 0.4], rtol=1e-6)
    # a constant-speed profile is further away; a skewed (late-peak) one peaks late
    flat = velocity.similarity_to_minimum_jerk(np.ones(n), dt)
    assert flat.peak_ratio < 1 and flat.nrmse > 0.2
    tau = np.linspace(0, 1, n)
    late = velocity.similarity_to_minimum_jerk(tau**3 * (1 - tau), dt)
    assert late.peak_time_fraction == 0.75 and late.corr < 0.99


def _synthetic_tap(dt=0.002):
    """Rest 0.05 s, minimum-jerk reach of 0.15 s, 0.1 s slow creep down, contact."""
    n_rest, n_move, n_creep = 25, 76, 51
    v_move = velocity.minimum_jerk_profile(0.1, (n_move - 1) * dt, n_move)
    v = np.concatenate([np.zeros(n_rest), v_move[:-1], np.full(n_creep, 0.02)])
    tau = np.linspace(0, 1, n_move)
    bump = 0.03 * np.sin(np.pi * tau[:-1]) ** 2 * (tau[:-1] < 0.4) + 0.03 * (tau[:-1] >= 0.4)
    bump[tau[:-1] >= 0.4] = 0.03 - 0.02 * (tau[:-1][tau[:-1] >= 0.4] - 0.4) / 0.6
    h = np.concatenate([np.zeros(n_rest), bump, np.linspace(0.01, 0.0, n_creep)])
    return v, h, n_rest, n_rest + n_move - 1 + n_creep - 1


def test_phases():
    dt = 0.002
    v, h, onset, contact = _synthetic_tap(dt)
    p = velocity.phases(v, h, dt, touch_down_index=contact, liftoff_index=onset)
    assert p.onset == onset and p.contact == contact
    assert p.apex == onset + int(np.argmax(h[onset:]))
    assert p.peak_index == onset + 37 and p.onset <= p.apex <= p.slow <= p.contact
    # pointing ends where the speed first drops below 10 % of its peak after the peak
    peak = v.max()
    assert v[p.slow] < 0.1 * peak <= v[p.slow - 1]
    np.testing.assert_allclose(sum(p.durations.values()), p.movement_time)
    np.testing.assert_allclose(p.movement_time, (contact - onset) * dt)
    assert p.peak_speeds["touch_down"] < 0.1 * peak
    # onset detection (no liftoff_index): first sample >= 10 % of the peak
    q = velocity.phases(v, h, dt, touch_down_index=contact)
    assert q.onset == int(np.flatnonzero(v >= 0.1 * peak)[0]) and q.onset > onset
    # hitting the screen fast: no touch-down phase
    r = velocity.phases(v, h, dt, touch_down_index=onset + 50, liftoff_index=onset)
    assert r.slow == r.contact and r.durations["touch_down"] == 0.0
    assert np.isnan(r.peak_speeds["touch_down"])
    with pytest.raises(ValueError):
        velocity.phases(v, h, dt, touch_down_index=10, liftoff_index=20)


def test_mean_band():
    profiles = np.stack([np.full(5, float(i)) for i in range(101)])
    m, lo, hi = velocity.mean_band(profiles)
    np.testing.assert_allclose([m[0], lo[0], hi[0]], [50.0, 2.5, 97.5])
    m, lo, hi = velocity.mean_band(profiles, method="sd")
    sd = np.std(np.arange(101.0), ddof=1)
    np.testing.assert_allclose([lo[0], hi[0]], [50 - sd, 50 + sd])
    padded = velocity.pad([[1.0, 1.0, 1.0], [3.0]])
    np.testing.assert_allclose(velocity.mean_band(padded)[0], [2.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="differ in length"):
        velocity.mean_band([[1.0, 2.0], [1.0]])


# ---------------------------------------------------------------- DTW and mocap


def test_dtw_hand_computed():
    # costs |a_i - b_j|; best path (0,0)->(1,0)->(2,1): 0 + 1 (horizontal, weight 1)
    # + 2 * 0 (diagonal, weight 2) = 1; normalised by N + M = 5
    a = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    b = np.array([[0.0, 0, 0], [2, 0, 0]])
    assert adtw.dtw_distance(a, b) == pytest.approx(0.2, abs=1e-15)
    assert adtw.dtw_distance(b, a) == pytest.approx(0.2, abs=1e-15)
    assert adtw.dtw_distance(a, a) == 0.0
    # a constant offset c on N samples: diagonal path, (1 + 2 (N - 1)) c / 2N
    assert adtw.dtw_distance(a, a + [0, 0, 0.01]) == pytest.approx(0.01 * 5 / 6, rel=1e-12)


def test_dtw_matches_dtw_python():
    import dtw

    rng = np.random.default_rng(3)
    a = np.cumsum(rng.normal(size=(40, 3)), axis=0)
    b = np.cumsum(rng.normal(size=(55, 3)), axis=0)
    ref = dtw.dtw(a, b, dist_method="euclidean", step_pattern=dtw.symmetric2)
    assert adtw.dtw_distance(a, b) == pytest.approx(ref.normalizedDistance, rel=1e-12)
    assert ref.normalizedDistance == pytest.approx(ref.distance / (40 + 55), rel=1e-12)


def test_pairwise_groups():
    base = np.stack([np.linspace(0, 0.1, 20), np.zeros(20), np.zeros(20)], axis=1)
    groups = {"P1": [base, base + [0, 0, 0.001]], "P2": [base + [0, 0, 0.01]], "P3": []}
    df = adtw.pairwise_groups(groups, sim=[base])
    assert list(df.columns) == ["kind", "group_a", "group_b", "index_a", "index_b", "distance"]
    assert (df.kind == "within").sum() == 1 and (df.kind == "between").sum() == 2
    assert (df.kind == "sim").sum() == 3
    w = df[df.kind == "within"].iloc[0]
    assert (w.group_a, w.group_b) == ("P1", "P1") and w.distance == pytest.approx(0.001 * 39 / 40)
    between = df[df.kind == "between"].sort_values("index_a").distance.to_numpy()
    np.testing.assert_allclose(between, [0.01 * 39 / 40, 0.009 * 39 / 40])
    sim = df[df.kind == "sim"]
    assert set(sim.group_a) == {"sim"}
    np.testing.assert_allclose(sim.distance, [0.0, 0.001 * 39 / 40, 0.01 * 39 / 40], atol=1e-15)
    df2 = adtw.pairwise_groups(groups, sim={"accurate": [base]}, within=False, between=False)
    assert set(df2.kind) == {"sim"} and set(df2.group_a) == {"accurate"}


def test_resample():
    t = np.array([0.0, 0.1, 0.3, 0.4])
    x = np.stack([t, 2 * t, 0 * t], axis=1)
    r = adtw.resample(x, t, 20.0)
    assert r.shape == (9, 3)
    np.testing.assert_allclose(r[:, 0], np.arange(9) / 20.0)
    np.testing.assert_allclose(r[:, 1], 2 * np.arange(9) / 20.0)
    with pytest.raises(ValueError, match="increasing"):
        adtw.resample(x, t[::-1], 20.0)


def _write(tmp_path, text, name="mocap.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = """participant,trial,condition,t,x,y,z
P1,1,fast,0.0,0.0,0.0,0.0
P1,1,fast,0.1,0.01,0.0,0.0
P1,1,accurate,0.0,1.0,0.0,0.0
P1,1,accurate,0.2,1.0,0.02,0.0
P1,1,fast,0.2,0.02,0.0,0.0
P2,7,fast,0.5,0.0,0.0,0.1
P2,7,fast,0.6,0.0,0.0,0.2
"""


def test_read_mocap_csv(tmp_path):
    p = _write(tmp_path, GOOD)
    trials = adtw.read_mocap_trials(p)
    assert [(t.participant, t.condition, t.trial) for t in trials] == [
        ("P1", "fast", "1"), ("P1", "accurate", "1"), ("P2", "fast", "7")]
    np.testing.assert_allclose(trials[0].t, [0.0, 0.1, 0.2])  # non-contiguous rows joined
    data = adtw.read_mocap_csv(p)
    assert list(data) == ["P1", "P2"] and len(data["P1"]) == 2
    assert data["P1"][0].shape == (3, 3)
    fast = adtw.read_mocap_csv(p, condition="fast")
    assert [len(v) for v in fast.values()] == [1, 1]
    r = adtw.read_mocap_csv(p, condition="accurate", rate=10.0)
    np.testing.assert_allclose(r["P1"][0][:, 1], [0.0, 0.01, 0.02])


@pytest.mark.parametrize(
    "text, match",
    [
        ("participant,trial,t,x,y,z\nP1,1,0,0,0,0\n", r"missing column\(s\) condition"),
        ("participant,trial,condition,t,x,y\nP1,1,f,0,0,0\n", r"missing column\(s\) z"),
        (GOOD + "P2,7,fast,0.7,0.0,,0.3\n", r"line 9: column 'y' is NaN"),
        (GOOD + "P2,7,fast,0.7,0.0,nan,0.3\n", r"line 9: column 'y' is NaN"),
        (GOOD + "P2,7,fast,0.7,abc,0.0,0.3\n", r"line 9: column 'x' .*'abc'"),
        (GOOD + "P2,7,fast,0.6,0.0,0.0,0.3\n", r"line 9: t = 0.6 does not increase.*line 8"),
        (GOOD + ",7,fast,0.9,0.0,0.0,0.3\n", r"line 9: empty 'participant'"),
        ("participant,trial,condition,t,x,y,z\n", "no data rows"),
        ("", "empty file"),
    ],
)
def test_read_mocap_csv_errors(tmp_path, text, match):
    p = _write(tmp_path, text, "bad.csv")
    with pytest.raises(ValueError, match=match) as e:
        adtw.read_mocap_csv(p)
    assert "bad.csv" in str(e.value)


# ---------------------------------------------------------------- Consumed Endurance


def test_endurance_time_known_values():
    e = effort.endurance_time([16.0, 30.0, 50.0, 100.0])
    np.testing.assert_allclose(e, [1164.0, 159.0, 64.9, 6.9], rtol=0.01)
    assert np.all(np.isinf(effort.endurance_time([15.0, 10.0, 0.0])))


def test_consumed_endurance_constant_force():
    fmax = np.array([100.0, 200.0, 400.0])
    T, dt = 500, 0.01
    force = np.tile([-50.0, 40.0, 10.0], (T, 1))  # 50 %, 20 %, 2.5 %
    ce = effort.consumed_endurance(force, fmax, dt)
    e50 = float(effort.endurance_time(50.0))
    np.testing.assert_allclose(ce["total"], T * dt / e50 * 100, rtol=1e-12)
    np.testing.assert_allclose(ce["peak"], 100 / e50)
    np.testing.assert_allclose(ce["rate"], 100 / e50)
    e20 = float(effort.endurance_time(20.0))
    np.testing.assert_allclose(ce["per_muscle"], [T * dt / e50 * 100, T * dt / e20 * 100, 0.0])
    only = effort.consumed_endurance(force, fmax, dt, select=[1, 2])
    np.testing.assert_allclose(only["total"], T * dt / e20 * 100)
    assert only["per_muscle"][0] == 0.0


def test_effort_table_and_ordering():
    def res(total, peak):
        return {"total": total, "peak": peak}

    groups = {
        "accurate": [res(6.0, 1.0), res(7.0, 1.2)],
        "normal": [res(5.0, 2.0), res(5.5, 2.2)],
        "fast": [res(3.0, 4.0), res(3.2, 4.4)],
    }
    tab = effort_stats.effort_table(groups)
    assert len(tab) == 6
    row = tab[(tab.group == "accurate") & (tab.measure == "total")].iloc[0]
    assert row["mean"] == 6.5 and row["n"] == 2 and row.ci_lo < 6.5 < row.ci_hi
    assert effort_stats.effort_ordering(tab) == {"peak_increasing": True, "total_decreasing": True}
    groups["fast"] = [res(9.0, 0.1), res(9.5, 0.2)]
    assert effort_stats.effort_ordering(effort_stats.effort_table(groups), stat="median") == {
        "peak_increasing": False, "total_decreasing": False}


def test_range_excess_is_the_largest_excursion_past_a_joint_range():
    """How far a joint went past its range: the largest excess over joints and time, in
    degrees, named; zero and no name when every joint stayed inside."""
    import mujoco

    from l2m_jax import measures
    m = mujoco.MjModel.from_xml_string("""<mujoco><compiler angle="radian"/><worldbody><body>
      <joint name="a" type="hinge" limited="true" range="-0.5 0.5"/>
      <joint name="b" type="hinge" limited="true" range="0 1"/>
      <joint name="c" type="hinge"/><geom size=".1"/></body></worldbody></mujoco>""")
    ranges = measures.joint_ranges(m)
    assert ranges[3] == ("a", "b") and list(ranges[0]) == [0, 1]
    qpos = np.array([[0.0, 0.5, 9.0], [0.6, 0.5, 9.0], [0.0, -0.3, -9.0]])
    deg, name = measures.range_excess(qpos, ranges)
    assert name == "b" and deg == pytest.approx(np.degrees(0.3))
    assert measures.range_excess(qpos[:1], ranges) == (0.0, "")
    assert measures.range_excess(np.zeros((0, 3)), ranges) == (0.0, "")
