"""The robot backends: the symbolic blocks world, and the PyBullet robot.

``blocks`` and ``scenario`` are the symbolic world (fast, no physics). The
rest is section 4 of the paper in PyBullet, two Franka Panda arms standing in
for Baxter's; its modules, one concept each:

- ``sim``: one physics client, so several worlds share a process.
- ``scene``: table and block geometry that every world (real, mind's eye) builds.
- ``labels``: the labelled-cube textures and mesh, made at run time with OpenCV.
- ``panda``: the arm model (joint indices, home pose, loading).
- ``camera``: the wrist camera's intrinsics, pose and rendering.
- ``kinematics``: the arm's own IK/FK, in a private world that holds only the arm.
- ``vision``: finding and identifying blocks in a camera frame.
- ``world``: the world node N0 and its sensing / task-parameter functions.
- ``belief`` and ``controller``: the arm controller nodes; ``grasp``: which way
  to turn the (wide) hand over a block.
- ``person``: a scripted person who helps and hinders.
- ``rig``: the world node and both controllers wired as a hierarchy;
  ``sequencer``: a node that feeds the controllers lists of goals (tests, demos).
- ``spatial``: the spatial node, the mind's eye (a second PyBullet world with
  object permanence) between the controllers and the TR node.
- ``demo_person``: a scenario's symbolic person edits carried out on real blocks.
- ``pybullet_run``: the whole of Figure 3 on a scenario (``run_pybullet``);
  ``video``: the world beside the mind's eye, the wrist cameras and the program's
  state, for ``--record`` (H.264) and ``--snapshot``.
"""
