"""Online guidance: the map grows as the vehicle drives, and the plan follows it (issue 7)."""

from .loop import STAGES, Cycle, DriveResult, GuidanceLoop
from .online_map import MapUpdate, OnlineMap
from .report import drive_summary, stage_percentiles

__all__ = ["GuidanceLoop", "DriveResult", "Cycle", "STAGES", "OnlineMap", "MapUpdate", "drive_summary",
           "stage_percentiles"]
