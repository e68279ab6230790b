"""ROS-free evaluation of tracking experiments: metrics, path error, reports."""

from .evaluate import (CHATTERING_KEY, ENCODER_STEP_RAD, error_in_steps,
                       evaluate_tracking, EvaluationResult, PATH_SIGNAL,
                       tracking_errors)
from .metrics import chattering_index, EI_MAX_RATIO, error_statistics, ErrorStats
from .path_error import clean_polyline, is_closed_polyline, signed_path_distance
from .report import (format_table, plot_tracking, write_csv, write_json,
                     write_markdown)

__all__ = [
    'CHATTERING_KEY', 'ENCODER_STEP_RAD', 'EI_MAX_RATIO', 'PATH_SIGNAL',
    'ErrorStats', 'EvaluationResult',
    'chattering_index', 'clean_polyline', 'error_in_steps', 'error_statistics',
    'evaluate_tracking', 'format_table', 'is_closed_polyline', 'plot_tracking',
    'signed_path_distance', 'tracking_errors', 'write_csv', 'write_json',
    'write_markdown',
]
