"""Eq. (2) on real FCL geometry: monotone in distance, a jump for the trajectory term, a broad phase."""

import math

import numpy as np
import pytest

from affordkb.geometry.bodies import body
from affordkb.geometry.sweeps import swept_volume
from affordkb.kb.params import param
from affordkb.perception.risk import reach, rho, risk_edges


def box(name, centre, size=(0.06, 0.06, 0.1)):
    c, h = np.asarray(centre, float), np.asarray(size, float) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
    return body(name, [corners])


def test_risk_rises_monotonically_as_objects_approach():
    risks = []
    for gap in [0.20, 0.10, 0.05, 0.02, 0.01, 0.0]:
        a, b = box("a", (0, 0, 0)), box("b", (0.06 + gap, 0, 0))
        e = risk_edges([a, b], source="a").edges
        risks.append(e[0].risk if e else 0.0)
        if e:
            assert e[0].distance == pytest.approx(gap, abs=1e-6)
            assert e[0].risk == pytest.approx(math.exp(-param("lambda_d") * gap))
    assert all(x < y for x, y in zip(risks, risks[1:])), risks
    assert risks[-1] == pytest.approx(1.0)


def test_trajectory_term_makes_the_risk_jump():
    a, b = box("a", (0, 0, 0)), box("b", (0.16, 0, 0))
    plain = risk_edges([a, b], source="a").edges[0]
    # A path that sweeps the hand through b: from above a, across to above b, down onto it.
    path = [np.eye(4) for _ in range(3)]
    for pose, xyz in zip(path, [(0, 0, 0.3), (0.16, 0, 0.3), (0.16, 0, 0.08)]):
        pose[:3, 3] = xyz
    crossed = risk_edges([a, b], source="a", path=swept_volume(path)).edges[0]
    assert not plain.trajectory and crossed.trajectory
    assert crossed.risk == pytest.approx(plain.risk * (1 + param("lambda_t")))
    # A path that stays clear of b leaves the risk as it was.
    away = [np.eye(4), np.eye(4)]
    away[0][:3, 3], away[1][:3, 3] = (0, 0, 0.3), (-0.2, 0, 0.3)
    assert risk_edges([a, b], source="a", path=swept_volume(away)).edges[0].risk == pytest.approx(plain.risk)


def test_eq2():
    assert rho(0.0, False) == 1.0
    assert rho(0.05, True) == pytest.approx(math.exp(-param("lambda_d") * 0.05) * (1 + param("lambda_t")))


def test_broad_phase_does_far_fewer_exact_calls_than_pairs():
    rng = np.random.default_rng(0)
    bodies = [box(f"o{i}", (rng.uniform(-2, 2), rng.uniform(-2, 2), 0)) for i in range(60)]
    stats = risk_edges(bodies)
    n_pairs = 60 * 59 // 2
    assert stats.exact_calls < n_pairs / 10, stats.exact_calls
    # Every pair it skipped was out of reach: brute force finds no edge it missed.
    brute = []
    for i, a in enumerate(bodies):
        for b in bodies[i + 1:]:
            brute += [(e.source, e.target) for e in risk_edges([a, b], source=a.name).edges]
    assert {(e.source, e.target) for e in stats.edges} == {tuple(sorted(p)) for p in brute}
    assert reach(False) < reach(True)


def test_moving_a_body_updates_its_risk():
    a, b = box("a", (0, 0, 0)), box("b", (0.30, 0, 0))
    far = risk_edges([a, b], source="a").edges
    delta = np.eye(4)
    delta[:3, 3] = (0.22, 0, 0)  # a now ends 2 cm from b
    a.move(delta)
    near = risk_edges([a, b], source="a").edges[0]
    assert near.distance == pytest.approx(0.02, abs=1e-6)
    assert not far or far[0].risk < near.risk
