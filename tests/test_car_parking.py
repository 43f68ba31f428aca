"""The paper's car-parking example (section 3) run on the hierarchy."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from examples.car_parking import (
    BACKWARD,
    FORWARD,
    ON_TARGET,
    STOP,
    TOO_CLOSE,
    TOO_FAR,
    CarModel,
    KalmanNode,
    build_car_hierarchy,
    classify,
    draw_png,
    fuse_gaussians,
    in_band,
    main,
    parked,
    run,
)

SEEDS = range(50)
ROOT = Path(__file__).resolve().parent.parent

positive = st.floats(1e-3, 10.0)
position = st.floats(-10.0, 10.0)


@settings(max_examples=200, deadline=None)
@given(position, positive, position, positive, position, positive)
def test_fusion_of_three_gaussians_matches_the_closed_form(
    x: float, sx: float, xc: float, sc: float, xl: float, sl: float
) -> None:
    mean, sigma = fuse_gaussians((x, sx), (xc, sc), (xl, sl))
    vx, vc, vl = sx * sx, sc * sc, sl * sl
    pairwise = vx * vl + vx * vc + vc * vl
    # The paper's x' is right ...
    assert mean == pytest.approx((xc * vx * vl + xl * vx * vc + x * vc * vl) / pairwise, abs=1e-9)
    # ... its sigma' is not: the variance is vx vc vl / (sum of pairwise products).
    assert sigma * sigma == pytest.approx(vx * vc * vl / pairwise, rel=1e-9)
    assert sigma * sigma == pytest.approx(1 / (1 / vx + 1 / vc + 1 / vl), rel=1e-9)


def test_papers_printed_sigma_formula_differs() -> None:
    paper = 1.0 / (1.0 + 1.0 + 1.0)  # s_c^2 s_l^2 s_x^2 / (s_c^2 + s_l^2 + s_x^2), all sigmas 1
    assert fuse_gaussians((0.0, 1.0), (0.0, 1.0), (0.0, 1.0))[1] == pytest.approx(math.sqrt(1 / 3))
    assert paper != pytest.approx(math.sqrt(1 / 3))


def test_kalman_node_updates() -> None:
    model = CarModel()
    node = KalmanNode(model)
    prior = (0.5, 0.1)
    reading = ((0.52, model.camera_sigma), (0.49, model.laser_sigma))
    assert node.observation_update(frozenset({reading}), prior) == pytest.approx(
        fuse_gaussians(prior, *reading)
    )
    assert node.observation_update(frozenset(), prior) == prior
    # Prediction: the mean moves, the variances add.
    x, sigma = node.action_update(frozenset({BACKWARD}), prior)
    assert x == pytest.approx(0.49)
    assert sigma == pytest.approx(math.hypot(0.1, model.motion_noise))
    assert node.action_update(frozenset({STOP}), prior) == pytest.approx(
        (0.5, math.hypot(0.1, model.rest_noise))
    )


def test_symbolic_bands_and_the_x_equals_0_2_decision() -> None:
    assert classify(0.1999) == TOO_CLOSE
    assert classify(0.2) == ON_TARGET  # undefined in the paper; the band is [0.2, 0.3]
    assert classify(0.25) == ON_TARGET
    assert classify(0.3) == ON_TARGET
    assert classify(0.3001) == TOO_FAR


def test_hierarchy_shape() -> None:
    hierarchy = build_car_hierarchy(0)
    assert hierarchy.sensing_order() == ("world", "kalman", "symbolic")
    assert hierarchy.action_order() == ("symbolic", "kalman", "world")


def test_symbolic_commands_reach_the_actuators_with_consistent_signs() -> None:
    history = run(seed=3, steps=100)
    for record in history[1:]:
        expected = {TOO_FAR: BACKWARD, TOO_CLOSE: FORWARD, ON_TARGET: STOP}[record.state]
        assert record.delta == expected
    # Too far at the start, the car reverses towards the wall until it is in the band.
    arrival = next(r.step for r in history[1:] if r.state != TOO_FAR)
    assert arrival >= 45
    assert all(history[i + 1].true_x < history[i].true_x for i in range(arrival - 1))
    assert in_band(history[arrival].belief_x)


def test_runs_are_reproducible() -> None:
    assert run(seed=7, steps=60) == run(seed=7, steps=60)
    assert run(seed=7, steps=60) != run(seed=8, steps=60)


def test_the_car_parks_on_many_seeds() -> None:
    histories = [run(seed, steps=100) for seed in SEEDS]
    assert sum(parked(h) for h in histories) >= 48
    for h in histories:
        last = h[-1]
        # The controller acts on the believed position, so every run ends stopped
        # with the belief in the band and the car within millimetres of it.
        assert last.delta == STOP
        assert in_band(last.belief_x)
        assert 0.2 - 0.003 <= last.true_x <= 0.3 + 0.003


def test_belief_tracks_the_true_position_within_its_own_uncertainty() -> None:
    errors = np.array([r.error / r.sigma for seed in SEEDS for r in run(seed, steps=100)])
    assert np.mean(np.abs(errors) <= 3) >= 0.99
    # Calibrated, not merely loose: about 95% within 2 sigma, E[z^2] about 1.
    assert 0.93 <= np.mean(np.abs(errors) <= 2) <= 0.98
    assert 0.8 <= np.mean(errors**2) <= 1.2


def test_png_is_drawn(tmp_path: Path) -> None:
    import cv2

    path = draw_png(run(seed=1, steps=80), tmp_path / "car.png")
    image = cv2.imread(str(path))
    assert image is not None and image.shape == (540, 960, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10  # something was drawn


def test_main_prints_the_table_and_result(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--seed", "2", "--steps", "80"]) == 0
    out = capsys.readouterr().out
    assert "step   true x  belief x    sigma  N2 state   action" in out
    assert "  80  " in out
    assert out.strip().splitlines()[-1].startswith("PARKED: true x = ")


def test_script_runs_from_the_command_line(tmp_path: Path) -> None:
    png = tmp_path / "plot.png"
    result = subprocess.run(
        [sys.executable, "examples/car_parking.py", "--seed", "4", "--steps", "70", "--png", png],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "PARKED" in result.stdout and png.exists()


def test_tr_program_as_n2_behaves_like_the_python_node() -> None:
    """N2 written as car_parking.tr gives the same actions, beliefs and states."""
    for seed in range(10):
        python_run = run(seed, 80, symbolic="python")
        tr_run = run(seed, 80, symbolic="tr")
        assert tr_run == python_run
