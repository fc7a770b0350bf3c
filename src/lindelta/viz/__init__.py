"""Visualisation of results: :func:`animate` draws the robot moving through a result."""

from .animate import animate, robot_points

__all__ = ["animate", "robot_points"]
