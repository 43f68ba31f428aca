"""The paper's running example (section 3): a car parks 0.2-0.3 m rear-to-wall.

Three nodes, bottom-up:

- ``world`` (N0): the true distance x from the car's rear to the wall, moved
  by the commanded displacement plus seeded Gaussian motion noise; phi_{0,1}
  reads it with a camera and a laser, two Gaussian sensors of different sigma.
- ``kalman`` (N1): a one-dimensional Kalman filter with belief <x, sigma>,
  initially <0.8, 0.1>; actions delta in {-0.01, 0, 0.01}; task parameters
  F1 / B1 select pi_F / pi_B, none selects pi_S (stop).
- ``symbolic`` (N2): too_far / too_close / on_target, read off the believed
  x by phi_{1,2}; its policy commands B2 when too far and F2 when too close.

The band is closed, [0.2, 0.3]: the paper's phi_{1,2} (x < 0.2, 0.2 < x <= 0.3,
x > 0.3) leaves x == 0.2 undefined and we call it on_target.

Run ``python examples/car_parking.py [--seed N] [--steps N] [--png FILE]``
(``--sweep N`` prints parking and tracking statistics over seeds 0..N-1);
``run(seed, steps)`` returns the history for tests and other scripts.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from trlang.program import load_program  # noqa: E402
from trlang.runtime.hierarchy import (  # noqa: E402
    ActiveHierarchy,
    Connection,
    Hierarchy,
    HierarchyError,
    Node,
    Policy,
)
from trlang.runtime.tr_node import TRNode  # noqa: E402

Gaussian = tuple[float, float]
"""A position estimate <x, sigma>: mean and standard deviation, in metres."""

Reading = tuple[Gaussian, Gaussian]
"""One camera-laser pair of observations <<x_c, sigma_c>, <x_l, sigma_l>> (O_1)."""

TARGET_LOW, TARGET_HIGH = 0.2, 0.3
STEP = 0.01

# Signs.  x is the distance from the car's *rear* to the wall ("rear-to-wall"),
# so driving forward takes the car away from the wall (pi_F: +0.01) and reversing
# takes it towards the wall (pi_B: -0.01).  With that reading the paper's example
# is consistent as printed and we keep all of it: too_far -> {B2} -> psi_{2,1} ->
# {B1} -> pi_B -> -0.01 (back towards the wall), too_close -> {F2} -> {F1} -> pi_F
# -> +0.01 (pull away from it).
FORWARD, STOP, BACKWARD = STEP, 0.0, -STEP


@dataclass(frozen=True)
class CarModel:
    """The physical constants, shared by the world and by the filter's model of it.

    The filter is matched to the world (same noise figures), which is what makes
    its sigma an honest error bar.  Motion noise applies only when the car
    moves: a stopped car stays put, so once parked its estimate keeps sharpening.
    """

    start: float = 0.8
    initial_sigma: float = 0.1
    camera_sigma: float = 0.03
    laser_sigma: float = 0.005
    motion_noise: float = 0.002  # std of the displacement error of one move
    rest_noise: float = 0.0  # std of the drift of a stopped car

    def process_noise(self, delta: float) -> float:
        """The standard deviation added to the position by commanding ``delta``."""
        return self.motion_noise if delta != 0.0 else self.rest_noise


def fuse_gaussians(*estimates: Gaussian) -> Gaussian:
    """The product of independent Gaussian estimates of one quantity, as <mean, sigma>.

    The mean is the precision-weighted mean and the variance the inverse of the
    summed precisions: for three, 1/sigma'^2 = 1/s1^2 + 1/s2^2 + 1/s3^2.
    """
    precisions = [1.0 / (sigma * sigma) for _, sigma in estimates]
    total = sum(precisions)
    mean = sum(p * x for p, (x, _) in zip(precisions, estimates, strict=True)) / total
    return mean, math.sqrt(1.0 / total)


# -- N0: the world ---------------------------------------------------------------------


@dataclass(repr=False)
class CarWorld:
    """The world's state S_0: the true position and the noise sources, mutated in place."""

    x: float
    motion_rng: np.random.Generator
    sensor_rng: np.random.Generator

    def __repr__(self) -> str:
        return f"CarWorld(x={self.x:.4f})"


class World(Node[CarWorld, float, float, object]):
    """N0: the car and its wall; its actions are the displacements its parent commands."""

    def __init__(self, seed: int, model: CarModel) -> None:
        super().__init__("world")
        self.seed = seed
        self.model = model

    def initial_belief(self) -> CarWorld:
        # Separate streams, so that sensing and motion noise do not depend on
        # how many draws the other one made.
        motion, sensor = np.random.SeedSequence(self.seed).spawn(2)
        return CarWorld(
            self.model.start, np.random.default_rng(motion), np.random.default_rng(sensor)
        )

    def initial_policy(self) -> Policy[CarWorld, float]:
        return _command(frozenset())

    def select_policy(self, task_parameters: frozenset[float]) -> Policy[CarWorld, float]:
        return _command(task_parameters)

    def action_update(self, actions: frozenset[float], belief: CarWorld) -> CarWorld:
        delta = sum(actions)
        noise = self.model.process_noise(delta)
        moved = belief.x + delta + (belief.motion_rng.normal(0.0, noise) if noise > 0 else 0.0)
        belief.x = max(0.0, moved)  # the wall
        return belief


def _command(deltas: frozenset[float]) -> Policy[CarWorld, float]:
    return lambda world: deltas


def camera_and_laser(model: CarModel) -> Callable[[CarWorld], frozenset[Reading]]:
    """phi_{0,1}: one camera and one laser reading of the true x, each a Gaussian."""

    def sense(world: CarWorld) -> frozenset[Reading]:
        camera = float(world.sensor_rng.normal(world.x, model.camera_sigma))
        laser = float(world.sensor_rng.normal(world.x, model.laser_sigma))
        return frozenset({((camera, model.camera_sigma), (laser, model.laser_sigma))})

    return sense


def actuate(actions: frozenset[float]) -> frozenset[float]:
    """psi_{1,0}: the commanded displacement goes to the actuators unchanged."""
    return actions


# -- N1: the Kalman filter -------------------------------------------------------------


def pi_forward(belief: Gaussian) -> frozenset[float]:
    """pi_F: drive forward, away from the wall."""
    return frozenset({FORWARD})


def pi_backward(belief: Gaussian) -> frozenset[float]:
    """pi_B: reverse, towards the wall."""
    return frozenset({BACKWARD})


def pi_stop(belief: Gaussian) -> frozenset[float]:
    """pi_S: stay; the initial policy."""
    return frozenset({STOP})


class KalmanNode(Node[Gaussian, float, str, Reading]):
    """N1: tracks <x, sigma> by fusing camera and laser readings with its prediction."""

    def __init__(self, model: CarModel) -> None:
        super().__init__("kalman")
        self.model = model

    def initial_belief(self) -> Gaussian:
        return self.model.start, self.model.initial_sigma

    def initial_policy(self) -> Policy[Gaussian, float]:
        return pi_stop

    def select_policy(self, task_parameters: frozenset[str]) -> Policy[Gaussian, float]:
        """lambda_1: {F1} -> pi_F, {B1} -> pi_B, {} -> pi_S."""
        if task_parameters == {"F1"}:
            return pi_forward
        if task_parameters == {"B1"}:
            return pi_backward
        if not task_parameters:
            return pi_stop
        raise HierarchyError(f"kalman: no policy for task parameters {set(task_parameters)}")

    def observation_update(self, observations: frozenset[Reading], belief: Gaussian) -> Gaussian:
        """tau_1: the Kalman correction, the product of the prior and every reading.

        The paper gives
            sigma_x' = sigma_xc^2 sigma_xl^2 sigma_x^2 / (sigma_xc^2 + sigma_xl^2 + sigma_x^2),
        which is wrong: its denominator should be the sum of the pairwise products
        sigma_x^2 sigma_xl^2 + sigma_x^2 sigma_xc^2 + sigma_xc^2 sigma_xl^2 (as in its own
        formula for x'), and the result is then the variance, not the standard
        deviation.  We use the product of Gaussians, 1/sigma'^2 = sum of 1/sigma_k^2,
        whose mean is exactly the paper's x'.
        """
        estimates = [belief]
        for camera, laser in sorted(observations):
            estimates += [camera, laser]
        return fuse_gaussians(*estimates) if len(estimates) > 1 else belief

    def action_update(self, actions: frozenset[float], belief: Gaussian) -> Gaussian:
        """gamma_1: predict the move; the uncertainty grows by the motion noise.

        Independent errors add in variance, not in standard deviation, so
        sigma' = sqrt(sigma^2 + q^2).  The paper's sigma + v expresses the same
        idea (v the growth of sigma over one step); adding variances keeps the
        filter calibrated, which the tracking test relies on.
        """
        delta = sum(actions)
        x, sigma = belief
        q = self.model.process_noise(delta)
        return x + delta, math.sqrt(sigma * sigma + q * q)


# -- N2: the symbolic node -------------------------------------------------------------

TOO_FAR, TOO_CLOSE, ON_TARGET = "too_far", "too_close", "on_target"


def classify(x: float) -> str:
    """phi_{1,2} on a position: the band is closed, [0.2, 0.3].

    The paper maps x < 0.2 to too_close, 0.2 < x <= 0.3 to on_target and x > 0.3
    to too_far, leaving x == 0.2 undefined; we make it on_target.
    """
    if x < TARGET_LOW:
        return TOO_CLOSE
    if x <= TARGET_HIGH:
        return ON_TARGET
    return TOO_FAR


def symbolic_sensing(belief: Gaussian) -> frozenset[str]:
    """phi_{1,2}: the symbolic position of the believed x (sigma is not used)."""
    return frozenset({classify(belief[0])})


def symbolic_commands(actions: frozenset[str]) -> frozenset[str]:
    """psi_{2,1}: {F2} -> {F1}, {B2} -> {B1}, {} -> {}."""
    return frozenset({"F2": "F1", "B2": "B1"}[a] for a in actions)


def pi_symbolic(state: str) -> frozenset[str]:
    """pi_2^0: on_target -> {}, too_far -> {B2} (reverse), too_close -> {F2} (forward)."""
    return {ON_TARGET: frozenset(), TOO_FAR: frozenset({"B2"}), TOO_CLOSE: frozenset({"F2"})}[state]


class SymbolicNode(Node[str, str, object, str]):
    """N2: a top-level node whose belief is just the observed symbolic position."""

    def __init__(self) -> None:
        super().__init__("symbolic")

    def initial_belief(self) -> str:
        return ON_TARGET

    def initial_policy(self) -> Policy[str, str]:
        return pi_symbolic

    def observation_update(self, observations: frozenset[str], belief: str) -> str:
        """tau_2({x}, s) = x."""
        if len(observations) != 1:
            raise HierarchyError(f"symbolic: expected one observation, got {set(observations)}")
        return next(iter(observations))


# -- the hierarchy and a run ------------------------------------------------------------


TR_PROGRAM = Path(__file__).with_name("car_parking.tr")

#: the TR program's actions as N2's: forward is F2, backward is B2
TR_ACTIONS = {"forward": "F2", "backward": "B2"}


def tr_commands(actions: frozenset[str]) -> frozenset[str]:
    """psi_{2,1} for the TR version of N2: its actions, then as ``symbolic_commands``."""
    return symbolic_commands(frozenset(TR_ACTIONS[a] for a in actions))


def tr_symbolic_node() -> TRNode:
    """N2 written as the TR program ``car_parking.tr``; one update is one second."""
    node = TRNode(load_program(TR_PROGRAM), clock=lambda: float(node.updates), name="symbolic")
    node.updates = 0
    return node


def build_car_hierarchy(
    seed: int = 0, model: CarModel | None = None, symbolic: str = "python"
) -> Hierarchy:
    """H = ({N0, N1, N2}, N0, {<phi_{0,1}, psi_{1,0}>, <phi_{1,2}, psi_{2,1}>}).

    ``symbolic="tr"`` makes N2 the TR program ``car_parking.tr`` instead of the
    Python node: the hierarchy must behave the same."""
    model = model or CarModel()
    if symbolic == "tr":
        n2: Node = tr_symbolic_node()
        psi = tr_commands
    else:
        n2, psi = SymbolicNode(), symbolic_commands
    return Hierarchy(
        nodes=[World(seed, model), KalmanNode(model), n2],
        world="world",
        connections=[
            Connection("world", "kalman", camera_and_laser(model), actuate),
            Connection("kalman", "symbolic", symbolic_sensing, psi),
        ],
    )


def _symbolic_state(active_hierarchy: ActiveHierarchy) -> str:
    belief = active_hierarchy.node("symbolic").belief
    if isinstance(belief, str):
        return belief
    percepts = list(belief.store.percepts)  # the TR node: its one percept
    return percepts[0] if percepts else ON_TARGET


@dataclass(frozen=True)
class StepRecord:
    """The hierarchy after one update (step 0 is the initial active hierarchy)."""

    step: int
    true_x: float
    belief_x: float
    sigma: float
    state: str  # N2's belief
    delta: float | None  # N1's action; None before the first update

    @property
    def error(self) -> float:
        return self.true_x - self.belief_x


def _record(step: int, active_hierarchy: ActiveHierarchy) -> StepRecord:
    world = active_hierarchy.node("world").belief
    x, sigma = active_hierarchy.node("kalman").belief
    actions = active_hierarchy.node("kalman").actions
    return StepRecord(
        step=step,
        true_x=world.x,
        belief_x=x,
        sigma=sigma,
        state=_symbolic_state(active_hierarchy),
        delta=sum(actions) if actions else None,
    )


def run(
    seed: int = 0, steps: int = 100, model: CarModel | None = None, symbolic: str = "python"
) -> list[StepRecord]:
    """Run the hierarchy for ``steps`` updates; the history has ``steps + 1`` records."""
    active = build_car_hierarchy(seed, model, symbolic).start()
    n2 = active.node("symbolic").node
    history = [_record(0, active)]
    for step in range(1, steps + 1):
        if isinstance(n2, TRNode):
            n2.updates = step
        active.update()
        history.append(_record(step, active))
    return history


def in_band(x: float) -> bool:
    return TARGET_LOW <= x <= TARGET_HIGH


def parked(history: Sequence[StepRecord]) -> bool:
    """The car ends stopped with its true position inside the target band."""
    last = history[-1]
    return last.delta == STOP and in_band(last.true_x)


def stopped_since(history: Sequence[StepRecord]) -> int | None:
    """The first step from which the car has stayed stopped, or None if it still moves."""
    since = None
    for record in history[1:]:
        if record.delta == STOP:
            since = record.step if since is None else since
        else:
            since = None
    return since


# -- output -----------------------------------------------------------------------------


def format_table(history: Sequence[StepRecord]) -> str:
    head = f"{'step':>4}  {'true x':>7}  {'belief x':>8}  {'sigma':>7}  {'N2 state':<9}  action"
    rows = [head, "-" * len(head)]
    names = {FORWARD: "forward +0.01", STOP: "stop", BACKWARD: "back -0.01", None: "-"}
    for r in history:
        rows.append(
            f"{r.step:>4}  {r.true_x:7.4f}  {r.belief_x:8.4f}  {r.sigma:7.4f}  "
            f"{r.state:<9}  {names[r.delta]}"
        )
    return "\n".join(rows)


def summary(history: Sequence[StepRecord]) -> str:
    last = history[-1]
    tracked = sum(abs(r.error) <= 3 * r.sigma for r in history) / len(history)
    since = stopped_since(history)
    verdict = "PARKED" if parked(history) else "NOT PARKED"
    return (
        f"{verdict}: true x = {last.true_x:.4f} m, believed {last.belief_x:.4f} "
        f"+- {last.sigma:.4f} m, target [{TARGET_LOW}, {TARGET_HIGH}] m; "
        + (f"stopped since step {since}; " if since is not None else "still moving; ")
        + f"|true - belief| <= 3 sigma on {tracked:.1%} of steps"
    )


def draw_png(history: Sequence[StepRecord], path: str | Path) -> Path:
    """Plot true and believed x over time, with a +-2 sigma band, using OpenCV."""
    import cv2

    width, height = 960, 540
    left, right, top, bottom = 80, 30, 40, 60
    img = np.full((height, width, 3), 255, np.uint8)
    steps = max(1, history[-1].step)
    y_hi = max(max(r.belief_x + 2 * r.sigma for r in history), max(r.true_x for r in history))
    y_lo = min(0.0, min(r.belief_x - 2 * r.sigma for r in history))
    y_hi = math.ceil(y_hi * 10) / 10

    def px(step: float, x: float) -> tuple[int, int]:
        u = left + (width - left - right) * step / steps
        v = height - bottom - (height - top - bottom) * (x - y_lo) / (y_hi - y_lo)
        return round(u), round(v)

    band = img.copy()
    cv2.rectangle(band, px(0, TARGET_HIGH), px(steps, TARGET_LOW), (200, 235, 200), -1)
    upper = [px(r.step, r.belief_x + 2 * r.sigma) for r in history]
    lower = [px(r.step, r.belief_x - 2 * r.sigma) for r in reversed(history)]
    cv2.fillPoly(band, [np.array(upper + lower, np.int32)], (250, 215, 170))
    img = cv2.addWeighted(band, 0.7, img, 0.3, 0)

    ink, font = (60, 60, 60), cv2.FONT_HERSHEY_SIMPLEX
    cv2.rectangle(img, px(0, y_hi), px(steps, y_lo), ink, 1)
    for i in range(round((y_hi - y_lo) * 10) + 1):
        x = y_lo + i / 10
        cv2.line(img, px(0, x), (px(0, x)[0] - 5, px(0, x)[1]), ink, 1)
        cv2.putText(img, f"{x:.1f}", (px(0, x)[0] - 45, px(0, x)[1] + 5), font, 0.45, ink, 1)
    tick = max(1, round(steps / 10))
    for s in range(0, steps + 1, tick):
        u, v = px(s, y_lo)
        cv2.line(img, (u, v), (u, v + 5), ink, 1)
        cv2.putText(img, str(s), (u - 10, v + 22), font, 0.45, ink, 1)
    cv2.putText(img, "step", (width // 2 - 15, height - 15), font, 0.5, ink, 1)
    cv2.putText(img, "x (m)", (10, top - 15), font, 0.5, ink, 1)

    believed = np.array([px(r.step, r.belief_x) for r in history], np.int32)
    true = np.array([px(r.step, r.true_x) for r in history], np.int32)
    cv2.polylines(img, [believed], False, (200, 90, 20), 2, cv2.LINE_AA)
    cv2.polylines(img, [true], False, (30, 30, 200), 1, cv2.LINE_AA)

    legend = [
        ((30, 30, 200), "true x"),
        ((200, 90, 20), "believed x"),
        ((250, 215, 170), "believed +- 2 sigma"),
        ((200, 235, 200), "target [0.2, 0.3]"),
    ]
    for i, (colour, text) in enumerate(legend):
        y = top + 20 + 22 * i
        cv2.rectangle(img, (width - 230, y - 10), (width - 210, y + 4), colour, -1)
        cv2.putText(img, text, (width - 200, y + 2), font, 0.5, ink, 1, cv2.LINE_AA)
    cv2.putText(
        img, "car parking: N0 world, N1 Kalman, N2 symbolic", (left, 25), font, 0.55, ink, 1
    )

    path = Path(path)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")
    return path


def sweep(seeds: int, steps: int = 100) -> str:
    """Parking success and tracking statistics over seeds 0 .. seeds-1."""
    histories = [run(seed, steps) for seed in range(seeds)]
    misses = [(seed, h[-1]) for seed, h in enumerate(histories) if not parked(h)]
    z = np.array([r.error / r.sigma for h in histories for r in h])
    arrivals = sorted(next(r.step for r in h[1:] if r.state != TOO_FAR) for h in histories)
    lines = [
        f"seeds 0-{seeds - 1}, {steps} steps: parked {seeds - len(misses)}/{seeds}",
        f"tracking over {z.size} steps: |true - belief| <= 3 sigma {np.mean(abs(z) <= 3):.2%}, "
        f"<= 2 sigma {np.mean(abs(z) <= 2):.2%}, mean (error/sigma)^2 {np.mean(z**2):.3f}, "
        f"max |error|/sigma {np.max(abs(z)):.2f}",
        f"first step not too_far: min {arrivals[0]}, median {arrivals[len(arrivals) // 2]}, "
        f"max {arrivals[-1]}",
    ]
    lines += [
        f"  miss: seed {seed}, true x {r.true_x:.4f}, believed {r.belief_x:.4f} +- {r.sigma:.4f}"
        for seed, r in misses
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    parser.add_argument("--steps", type=int, default=100, help="updates to run (default 100)")
    parser.add_argument("--png", metavar="FILE", help="plot true vs believed x to FILE")
    parser.add_argument("--tr", action="store_true", help="run N2 as the TR program car_parking.tr")
    parser.add_argument(
        "--sweep", type=int, metavar="N", help="print statistics over seeds 0..N-1 instead"
    )
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be >= 1")
    if args.sweep is not None:
        if args.sweep < 1:
            parser.error("--sweep must be >= 1")
        print(sweep(args.sweep, args.steps))
        return 0
    symbolic = "tr" if args.tr else "python"
    history = run(args.seed, args.steps, symbolic=symbolic)
    print(build_car_hierarchy(args.seed, symbolic=symbolic))
    print()
    print(format_table(history))
    print()
    print(summary(history))
    if args.png:
        print(f"wrote {draw_png(history, args.png)}")
    return 0 if parked(history) else 1


if __name__ == "__main__":
    sys.exit(main())
