import json

import numpy as np
import pytest
from closed_loop_helpers import PerceivingExpert

from rivervln.closed_loop import ClosedLoopConfig, ClosedLoopSession, EpisodeRecord
from rivervln.closed_loop.metrics import episode_metrics
from rivervln.closed_loop.record import ObservationEntry, RecordFormatError
from rivervln.closed_loop.runner import StateLog
from rivervln.language import decompose


def _json(value):
    return json.loads(json.dumps(value))


@pytest.fixture(scope="module")
def short_episode(left_scenario, renderer):
    """The left route's first 60 % of the expert's time by a phase-reporting agent, with the running
    metrics and the record's metrics taken after every decision."""
    sc = left_scenario
    plan = decompose(sc.instruction)
    sess = ClosedLoopSession(sc, plan, renderer, ClosedLoopConfig(time_limit_factor=0.6))
    agent = PerceivingExpert(sc.reference_path)
    agent.reset(sc.instruction, plan)
    new, pairs = sess.reset(), []
    while not sess.done:
        for obs in new:
            agent.observe(obs)
            sess.probe.attach(agent.report())
        new = sess.step(agent.act())
        pairs.append((sess.metrics(), episode_metrics(sess.record()), episode_metrics(_json(sess.record().to_dict()))))
    return sess, pairs


def test_the_running_metrics_equal_the_records_at_every_decision(short_episode):
    sess, pairs = short_episode
    assert len(pairs) >= 10
    for i, (running, typed, from_json) in enumerate(pairs):
        assert running == typed == from_json, f"decision {i}"
    assert pairs[-1][0]["p_total"] > 20 and pairs[-1][0]["g_total"] > 0, "phase and grounding counts are exercised"
    assert sess.outcome is not None


def test_the_record_round_trips_through_its_json(short_episode):
    sess, _ = short_episode
    rec = sess.record()
    rec.method, rec.group, rec.metrics = "expert", "left", episode_metrics(rec)
    data = _json(rec.to_dict())
    assert list(data)[-3:] == ["method", "group", "metrics"], "the evaluator's keys follow, only when set"
    again = EpisodeRecord.from_dict(data)
    assert _json(again.to_dict()) == data
    assert again.plan == rec.plan and again.spec == rec.spec and again.outcome == rec.outcome
    assert np.array_equal(again.trajectory, rec.trajectory) and again.trajectory.shape[1] == 7
    assert all(isinstance(o, ObservationEntry) for o in again.observations)


def test_malformed_records_are_named(short_episode):
    data = _json(short_episode[0].record().to_dict())
    with pytest.raises(RecordFormatError, match="lacks \\['trajectory'\\]"):
        EpisodeRecord.from_dict({k: v for k, v in data.items() if k != "trajectory"})
    with pytest.raises(RecordFormatError, match="unknown key.*'colour'"):
        EpisodeRecord.from_dict(data | {"colour": "red"})
    bad_obs = data | {"observations": [{k: v for k, v in data["observations"][0].items() if k != "true_phase"}]}
    with pytest.raises(RecordFormatError, match="an observation has keys"):
        EpisodeRecord.from_dict(bad_obs)
    with pytest.raises(RecordFormatError, match="malformed"):
        EpisodeRecord.from_dict(data | {"trajectory": [[1.0, 2.0]]})
    with pytest.raises(RecordFormatError, match="a JSON object"):
        EpisodeRecord.from_dict([data])


def test_the_state_log_grows_past_its_capacity():
    log = StateLog(capacity=4)
    rows = [tuple(float(i * 7 + j) for j in range(7)) for i in range(1000)]
    for i, r in enumerate(rows):
        log.append(r)
        if i in (0, 3, 4, 999):
            assert np.array_equal(log.rows, np.array(rows[:i + 1])) and len(log) == i + 1
