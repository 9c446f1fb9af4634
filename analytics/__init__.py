"""Jump analytics: feet, landings, jumps and session figures from the estimator's contact stream.

Pure code over plain data: no I/O, no threads, no globals. See docs/analytics.md.
"""

from analytics.analyzer import JumpAnalyzer
from analytics.events import AnalyticsUpdate, FootState, Landing
from analytics.session import SessionFigures, SessionTracker
from analytics.settings import AnalyticsSettings

__all__ = [
    "AnalyticsSettings",
    "AnalyticsUpdate",
    "FootState",
    "JumpAnalyzer",
    "Landing",
    "SessionFigures",
    "SessionTracker",
]
