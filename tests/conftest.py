"""Agents raise Python's recursion limit (trlang.runtime.agent.RECURSION_LIMIT)
when the first one is made; raising it before any test keeps hypothesis from
warning that a test changed it."""

import sys

from trlang.runtime.agent import RECURSION_LIMIT

if sys.getrecursionlimit() < RECURSION_LIMIT:
    sys.setrecursionlimit(RECURSION_LIMIT)
