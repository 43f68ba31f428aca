"""The cognitive hierarchy across processes and machines, over Zenoh.

Each node of a ``Hierarchy`` can run in its own process (``trc node``), its
connections carried as Zenoh publications and subscriptions; a coordinator
(``trc run --distributed``) starts the steps and watches the nodes. The
update order of the paper (Definitions 7-9) is kept by the data each node
waits for: ``docs/distributed.md`` describes the keys, the messages and the
two clocks (lockstep and free-running). ``trc run --zenoh KEY`` carries the
agent protocol of LANGUAGE.md section 6 over Zenoh instead.

Nothing here is imported by the language itself: ``eclipse-zenoh`` is the
``distributed`` extra.
"""

from trlang.distributed.plan import HierarchyPlan, NodeFault

__all__ = ["HierarchyPlan", "NodeFault"]
