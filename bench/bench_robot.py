"""Benchmarks of the PyBullet robot: camera, vision, physics, pick-and-place.

    python bench/bench_robot.py [--frames N] [--steps N]

Prints camera frames per second (the wrist camera at its resolution, arms
hidden as in use, and shown for comparison), detection time per frame,
physics steps per second with both arms moving, and the wall and simulated
time of one pick-and-place (one arm, then both arms at once).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from robot import scene, vision  # noqa: E402
from robot.kinematics import ArmModel  # noqa: E402
from robot.rig import Rig  # noqa: E402
from robot.sequencer import Sequencer, goal_parameters, status_sensing  # noqa: E402
from robot.world import ARMS, JointCommand, World  # noqa: E402
from trlang.runtime.hierarchy import Connection  # noqa: E402


def _world_with_blocks(seed: int = 0) -> tuple[World, dict[str, list[tuple[float, float]]]]:
    rng = np.random.default_rng(seed)
    world = World()
    spots = {}
    letters = iter("albtcoxyz")
    for table in ("left_table", "right_table"):
        spots[table] = scene.scatter(rng, 3, table, min_dist=0.1)
        for x, y in spots[table]:
            world.add_block(next(letters), (x, y, scene.level_z(1)), float(rng.uniform(-0.7, 0.7)))
    world.settle(0.3)
    return world, spots


def bench_camera(frames: int) -> None:
    world, _ = _world_with_blocks()
    spec = world.spec
    pose = world.hand_camera("left")
    # Look at the left table from the home height, as the controllers do.
    ctrl = ArmModel(scene.ARM_BASES["left"])
    cx, cy = scene.TABLES["left_table"].centre
    joints = ctrl.ik((cx, cy, scene.TABLE_TOP + 0.30), 0.0)
    pose = ctrl.camera(joints)
    from robot import camera

    for label, hidden in (
        ("arms hidden (as used)", (*world.arms.values(), world.floor)),
        ("arms and floor shown", ()),
    ):
        camera.render(world.sim, spec, pose, hidden)
        t0 = time.perf_counter()
        for _ in range(frames):
            image = camera.render(world.sim, spec, pose, hidden)
        dt = (time.perf_counter() - t0) / frames
        print(
            f"camera {spec.width}x{spec.height}, {label}: {1 / dt:7.1f} frames/s ({dt * 1000:.2f} ms)"
        )
    image = camera.render(world.sim, spec, pose, (*world.arms.values(), world.floor))
    t0 = time.perf_counter()
    for _ in range(frames):
        found = vision.detect(image, spec, pose)
    dt = (time.perf_counter() - t0) / frames
    print(
        f"detection {spec.width}x{spec.height}: {dt * 1000:.2f} ms/frame ({len(found)} blocks found)"
    )
    ctrl.close()
    world.close()


def bench_physics(steps: int) -> None:
    world, _ = _world_with_blocks()
    t0 = time.perf_counter()
    for k in range(steps):
        if k % 12 == 0:
            t = k * world.sim.timestep
            for i, arm in enumerate(ARMS):
                q = list(world._joint_targets[arm])
                q[0] = 0.4 * math.sin(2.0 * t + i)
                q[3] = -2.2 + 0.3 * math.sin(3.0 * t)
                world.apply([JointCommand(arm, tuple(q))])
        world.step()
    dt = time.perf_counter() - t0
    print(
        f"physics, both arms moving: {steps / dt:7.0f} steps/s ({steps} steps of {world.sim.timestep * 1000:.2f} ms simulated, real-time factor {steps * world.sim.timestep / dt:.1f})"
    )
    world.close()


def bench_pick_place() -> None:
    for arms in (("left",), ("left", "right")):
        world, spots = _world_with_blocks()
        goals: dict[str, list[tuple]] = {arm: [] for arm in ARMS}
        for arm in arms:
            (x0, y0), (x1, y1) = spots[scene.HOME_TABLE[arm]][:2]
            goals[arm] = [
                ("home",),
                ("pickup", x1, y1, scene.level_z(1)),
                ("putdown", x0, y0, scene.level_z(2)),
                ("home",),
            ]
        seq = Sequencer(goals)
        conns = [
            Connection(f"{a}_controller", seq.name, status_sensing(a), goal_parameters(a))
            for a in ARMS
        ]
        with Rig(world, [seq], conns) as rig:
            rig.update(20)  # reach home first: time only the pick-and-place
            start_sim, t0, updates = world.time, time.perf_counter(), 0
            while world.time < 60:
                rig.update()
                updates += 1
                p = rig.active.node(seq.name).belief
                if seq.finished(p) or seq.failed(p):
                    break
            wall = time.perf_counter() - t0
            ok = "ok" if seq.finished(p) else f"FAILED {seq.failed(p)}"
            sim = world.time - start_sim
            print(
                f"pick-and-place, {' and '.join(arms)} arm{'s' if len(arms) > 1 else ''}: {sim:.2f} s simulated, "
                f"{wall:.2f} s wall, {wall / updates * 1000:.1f} ms per update ({ok})"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--steps", type=int, default=2400)
    args = parser.parse_args()
    bench_camera(args.frames)
    bench_physics(args.steps)
    bench_pick_place()


if __name__ == "__main__":
    main()
