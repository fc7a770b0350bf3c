"""Visualisation of results: :func:`animate` draws the robot moving through a result
(an animated GIF); :func:`lindelta.viz.viewer.view` replays it in MuJoCo's viewer."""

from .animate import animate, robot_points

__all__ = ["animate", "robot_points"]
