"""The sim's parameter schema and its motion-capture model, without DDS."""

import dataclasses

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.simulation.mocap import mocap_step, MocapParams, MocapState
from ripf_nav.core.simulation.sim_robot_params import sim_streams, SimParams

#: The names and defaults sim_robot_node has always had (tests and scripts rely on them).
LEGACY_DEFAULTS = {
    'scenario': 'fixed_local_minima', 'mocap_rate': 100.0, 'command_timeout': 0.5,
    'pose_noise': (0.0, 0.0), 'pose_latency': 0.0, 'dropout_start': -1.0,
    'dropout_duration': 0.0, 'publish_clock': False, 'sim_speed': 1.0, 'seed': 0,
    'frame_id': 'world', 'enable_stamped_cmd_vel': False, 'controller_mode': 'adaptive',
    'offset': (0.0, 0.0),
}


def run(params, poses, rng=None, stamp0=100.0, rate=100.0):
    """Feed ``poses`` (one per tick) through the model; returns [(tick, measurement)]."""
    rng = rng if rng is not None else np.random.default_rng(0)
    state, out = MocapState(), []
    for tick, pose in enumerate(poses):
        t = tick / rate
        state, delivered = mocap_step(state, pose, t, stamp0 + t, params, rng)
        out.extend((tick, m) for m in delivered)
    return out, state


def test_schema_keeps_every_legacy_name_and_default_and_documents_each():
    fields = {f.name: f for f in dataclasses.fields(SimParams)}
    for name, default in LEGACY_DEFAULTS.items():
        assert fields[name].default == default, name
    assert fields['publish_goal'].default is False
    for fld in fields.values():
        assert fld.metadata['description'], fld.name
        if isinstance(fld.default, (int, float)) and not isinstance(fld.default, bool):
            assert fld.metadata['low'] is not None and fld.metadata['high'] is not None, fld.name


@pytest.mark.parametrize('name, value, match', [
    ('mocap_rate', 0.5, r'mocap_rate = 0.5: must be within \[1.0, 2000.0\]'),
    ('mocap_rate', 5000.0, 'mocap_rate'),
    ('sim_speed', 0.0, 'sim_speed'),
    ('pose_noise', (0.01,), 'pose_noise = \\[0.01\\]: expected 2 numbers'),
    ('pose_noise', (-0.1, 0.0), 'pose_noise'),
    ('pose_latency', float('nan'), 'pose_latency .*finite'),
    ('controller_mode', 'pid', 'controller_mode .*adaptive, fixed, oracle'),
    ('seed', -1, 'seed'),
    ('seed', 1.5, 'seed = 1.5: expected an integer'),
    ('offset', (0.0, float('inf')), 'offset'),
])
def test_bad_values_are_refused_naming_the_parameter(name, value, match):
    with pytest.raises(ParameterError, match=match):
        SimParams(**{name: value})


def test_mocap_defaults_deliver_the_true_pose_at_each_tick_unchanged():
    poses = [(0.1 * k, -0.2 * k, 0.01 * k) for k in range(50)]
    out, state = run(SimParams().mocap, poses)
    assert [tick for tick, _ in out] == list(range(50))
    assert [m[:3] for _, m in out] == poses
    assert [m[3] for _, m in out] == pytest.approx([100.0 + k / 100.0 for k in range(50)])
    assert state.pending == ()


def test_latency_delays_each_measurement_by_whole_ticks_and_keeps_its_stamp():
    params = MocapParams(latency=0.05)
    poses = [(float(k), 0.0, 0.0) for k in range(30)]
    out, state = run(params, poses)
    # measured at tick k, out at tick k + 5 (0.05 s at 100 Hz), stamped with tick k's time
    assert [(tick, m[0]) for tick, m in out] == [(k + 5, float(k)) for k in range(25)]
    assert all(m[3] == pytest.approx(100.0 + m[0] / 100.0) for _, m in out)
    assert len(state.pending) == 5


def test_dropout_takes_no_measurement_inside_the_window_in_simulated_time():
    params = MocapParams(dropout_start=0.25, dropout_duration=0.25)   # exact in binary
    out, _ = run(params, [(float(k), 0.0, 0.0) for k in range(60)])
    ticks = [tick for tick, _ in out]
    assert ticks == [k for k in range(60) if not 25 <= k < 50]
    assert not MocapParams(dropout_start=-1.0, dropout_duration=1e6).in_dropout(0.0)


def test_noise_has_the_configured_spread_and_uses_only_the_rng_given():
    params = MocapParams(noise_xy=0.01, noise_yaw=0.02)
    out, _ = run(params, [(1.0, 2.0, 0.5)] * 4000, rng=np.random.default_rng(7))
    errors = np.array([[m[0] - 1.0, m[1] - 2.0, m[2] - 0.5] for _, m in out])
    # sample std of 4000 Gaussians: within 5 % of sigma with overwhelming probability
    assert errors.std(axis=0) == pytest.approx([0.01, 0.01, 0.02], rel=0.05)
    assert abs(errors.mean(axis=0)).max() < 0.002
    again, _ = run(params, [(1.0, 2.0, 0.5)] * 4000, rng=np.random.default_rng(7))
    assert again == out


def test_no_draws_without_noise_so_the_stream_is_untouched():
    rng = np.random.default_rng(3)
    run(MocapParams(latency=0.02, dropout_start=0.1, dropout_duration=0.1),
        [(0.0, 0.0, 0.0)] * 40, rng=rng)
    assert rng.random() == np.random.default_rng(3).random()


def test_noise_and_disturbance_streams_are_independent_and_reproducible():
    noise, disturbance, scan = sim_streams(0)
    a, b, c = noise.normal(size=1000), disturbance.normal(size=1000), scan.normal(size=1000)
    assert not np.allclose(a, b) and not np.allclose(b, c)
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.15       # 1000 independent pairs: |r| ~ 0.03
    assert abs(np.corrcoef(b, c)[0, 1]) < 0.15 and abs(np.corrcoef(a, c)[0, 1]) < 0.15
    noise2, disturbance2, scan2 = sim_streams(0)
    assert np.array_equal(noise2.normal(size=1000), a)
    # drawing noise does not shift the disturbance or scan stream
    assert np.array_equal(disturbance2.normal(size=1000), b)
    assert np.array_equal(scan2.normal(size=1000), c)
    assert not np.array_equal(sim_streams(1)[0].normal(size=10), a[:10])
    # the scan's stream left the two older ones as they were (recorded runs stay reproducible)
    old_noise, old_disturbance = np.random.SeedSequence(0).spawn(2)
    assert np.array_equal(np.random.default_rng(old_noise).normal(size=1000), a)
    assert np.array_equal(np.random.default_rng(old_disturbance).normal(size=1000), b)


@settings(max_examples=60, deadline=None)
@given(latency=st.floats(0.0, 0.2), start=st.floats(-1.0, 1.0), length=st.floats(0.0, 0.5),
       ticks=st.integers(1, 150))
def test_every_delivery_is_a_measurement_in_order_and_on_time(latency, start, length, ticks):
    params = MocapParams(latency=latency, dropout_start=start, dropout_duration=length)
    poses = [(float(k), 0.0, 0.0) for k in range(ticks)]
    out, state = run(params, poses)
    measured = [k for k in range(ticks) if not params.in_dropout(k / 100.0)]
    delivered = [int(m[0]) for _, m in out]
    pending = [int(m[0]) for _, m in state.pending]
    assert delivered + pending == measured                     # nothing lost, nothing reordered
    for tick, m in out:
        assert m[3] + latency <= 100.0 + tick / 100.0 + 1e-9    # never early
        assert tick - int(m[0]) <= latency * 100.0 + 1 + 1e-6  # at the first tick it is due
