"""Polyline geometry: lengths, arc lengths, turning vertices, turn angles, curvature."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxnav.planning import geometry


def test_turning_points_counts_direction_changes_including_reversal():
    pts = [(0, 0), (0, 1), (0, 2), (1, 2), (1, 2), (0, 2)]
    np.testing.assert_array_equal(geometry.turning_points(pts), [2, 3])
    assert len(geometry.turning_points([(0, 0), (5, 5)])) == 0


def test_polyline_length_and_arc_lengths():
    pts = [(0, 0), (3, 4), (3, 5)]
    assert geometry.polyline_length(pts) == pytest.approx(6.0)
    assert geometry.polyline_length([(1, 1)]) == 0.0
    np.testing.assert_allclose(geometry.arc_lengths(pts), [0.0, 5.0, 6.0])
    np.testing.assert_allclose(geometry.segment_lengths(pts), [5.0, 1.0])


def test_drop_repeats_keeps_the_first_of_each_run():
    pts = np.array([(0, 0), (0, 0), (1, 0), (1, 0), (0, 0)])
    np.testing.assert_array_equal(geometry.drop_repeats(pts), [(0, 0), (1, 0), (0, 0)])


def test_turn_angles_are_wrapped_absolute_heading_changes():
    # right, then up (+90 deg), then back down-left (135 deg, wrapped), then straight
    pts = [(0, 0), (1, 0), (1, 1), (0, 0), (-1, -1)]
    np.testing.assert_allclose(
        geometry.turn_angles(pts), [math.pi / 2, 3 * math.pi / 4, 0.0], atol=1e-12
    )


def test_polyline_curvature_of_vertices_and_of_a_circle():
    # a polyline: curvature at its vertices, turn angle over the mean segment length
    s, kappa = geometry.polyline_curvature([(0, 0), (2, 0), (2, 1)])
    np.testing.assert_allclose(s, [2.0, 3.0])
    np.testing.assert_allclose(kappa, [(math.pi / 2) / 1.5, 0.0])
    # a trajectory with headings on a circle of radius 2: curvature 1/2
    theta = np.linspace(0.0, 1.0, 200)
    xy = np.stack([2 * np.sin(theta), 2 - 2 * np.cos(theta)], -1)
    _, kappa = geometry.polyline_curvature(xy, theta)
    np.testing.assert_allclose(kappa, 0.5, rtol=1e-4)
