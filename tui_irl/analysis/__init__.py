"""Analysis of recorded sessions: metrics, learning curves, policy quality — numpy only.

Terminal renderings (rich tables, plotext charts) live with the front ends; file figures import
their plotting library lazily.
"""

from tui_irl.analysis.metrics import (
    TABLE2,
    PolicyQuality,
    SessionMetrics,
    final_q,
    policy_quality,
    running_mean,
    session_metrics,
)

__all__ = [
    "TABLE2",
    "PolicyQuality",
    "SessionMetrics",
    "final_q",
    "policy_quality",
    "running_mean",
    "session_metrics",
]
