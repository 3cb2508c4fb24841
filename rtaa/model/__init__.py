"""The vehicle model shared by monitor and fallback (numpy, CasADi)."""

from rtaa.model.bicycle import (
    BicycleParams,
    bicycle_step,
    bicycle_step_at_slip,
    limit_acceleration,
)
from rtaa.model.command import Command, CommandPlan
from rtaa.model.fuel import FuelModel
from rtaa.model.platform import gap, lane_index, road_margin, ttc
from rtaa.model.predictor import SuccessorPredictor
from rtaa.model.reference import reference_frame, reference_step, reference_successors
from rtaa.model.tracking import TrackingControls, TrackingGains, tracking_controls
from rtaa.model.vehicle import ModelConfig, VehicleModel, frames_per_period

__all__ = [  # noqa: RUF022 (grouped by role, as STYLE.md asks)
    # commands
    "Command",
    "CommandPlan",
    # the model and its hot path
    "ModelConfig",
    "SuccessorPredictor",
    "VehicleModel",
    "frames_per_period",
    # its parts, on CasADi expressions
    "BicycleParams",
    "FuelModel",
    "TrackingControls",
    "TrackingGains",
    "bicycle_step",
    "bicycle_step_at_slip",
    "limit_acceleration",
    "tracking_controls",
    # numpy reference
    "reference_frame",
    "reference_step",
    "reference_successors",
    # platform-safety geometry
    "gap",
    "lane_index",
    "road_margin",
    "ttc",
]
