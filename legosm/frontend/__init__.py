"""LeGO-LOAM front end: range-image projection, ground marking, segmentation and features.

Lidar frame, REP-103 (x forward, y left, z up); metres, radians, seconds since the scan stamp.
"""
from legosm.frontend.features import Features, extract_features
from legosm.frontend.ground import ground_rows_for, mark_ground
from legosm.frontend.projection import RangeImage, project
from legosm.frontend.segmentation import SegmentedCloud, segment

__all__ = [
    "RangeImage", "project",
    "ground_rows_for", "mark_ground",
    "SegmentedCloud", "segment",
    "Features", "extract_features",
]
