"""The 0.1 flat layout still imports for one release: every public name of every old
module resolves to its new home, with a DeprecationWarning naming it."""

from __future__ import annotations

import importlib

import pytest

# the public names (__all__) of the 0.1 modules that moved, as released
OLD_NAMES = {
    "astar": ["HeuristicWeight", "AStarOptions", "PlanResult", "planner_options",
              "plan", "plan_xy", "kept_directions", "DIRECTIONS"],
    "batch": ["stack_pytrees", "stack_clearance_maps"],
    "costs": ["TERM_NAMES", "heading_term", "velocity_term", "clearance_term",
              "smooth_term", "raw_terms", "normalize", "weighted_sum"],
    "dwa": ["COMPILER_OPTIONS", "DWAInfo", "make_clearance_map", "lookup_clearance",
            "sample_controls", "rollout", "clearance_along", "select_control"],
    "dwa_numpy": ["ReferenceResult", "select_control"],
    "dynamics": ["step", "dynamic_window", "braking_command", "sinc",
                 "sinc_given_sin", "wrap_angle"],
    "grid": ["GridMap", "MapFormatError", "make_grid", "world_to_cell",
             "cell_to_world", "in_bounds", "is_free", "inflate", "clearance_field"],
    "keynodes": ["remove_collinear", "segment_free", "los_prune", "extract_key_nodes",
                 "turning_points", "polyline_length", "pad_key_nodes"],
    "lookup": ["make_clearance_map", "lookup_clearance", "bilinear", "materialize"],
    "mapio": ["MapFormatError", "ScenProblem", "read_movingai_map", "read_scen",
              "resolve_scen_map", "read_ros_map", "read_text_grid", "read_npy",
              "read_image", "load_map", "rows_to_grid", "write_movingai_map",
              "write_npy", "builtin_maps", "builtin_map", "paper_problems",
              "random_map"],
    "mission": ["REASONS", "MissionConfig", "DynamicObstacles", "MissionParams",
                "MissionSpec", "MissionCarry", "MissionMetrics", "init_carry",
                "advance", "metrics", "mission", "run_mission", "global_plan",
                "make_obstacles", "make_params", "make_spec", "scenario_params",
                "scenario_spec", "config_for", "MissionResult", "simulate",
                "to_numpy"],
    "missionspec": ["REASONS", "NEVER", "MissionConfig", "DynamicObstacles",
                    "MissionParams", "MissionSpec", "global_plan", "make_obstacles",
                    "make_params", "make_spec", "scenario_params", "scenario_spec",
                    "config_for", "MissionResult"],
    "plot": ["draw_grid", "plot_plan"],
    "plot_mission": ["plot_mission", "plot_missions", "plot_curvature",
                     "animate_mission", "polyline_curvature"],
    "provenance": ["versions", "fingerprint"],
    "randomstudy": ["DISC_RADIUS", "TRIGGER", "study_scenario", "study_scenarios",
                    "blocked", "collision_kind"],
    "reproduce": ["reproduce", "astar_tables", "random_study", "STUDY_WEIGHTS",
                  "METHODS"],
    "rosmap": ["read_ros_map", "gray_and_opaque"],
    "scenario": ["ScenarioError", "ObstacleSpec", "Scenario", "load_scenario",
                 "parse_scenario", "ROBOT_FIELDS", "WEIGHT_FIELDS", "PLANNERS"],
    "study": ["PlannerVariant", "RandomSuite", "Study", "load_study", "parse_study"],
    "sweep": ["RESULT_COLUMNS", "SweepResult", "missions", "run_study", "summarize"],
    "tune": ["Episode", "Surrogate", "TuneConfig", "TuneResult", "soft_control",
             "episode_loss", "loss", "to_raw", "from_raw", "update", "evaluate",
             "fit"],
}  # fmt: skip


# the top-level names of 0.1, all still public
OLD_TOP_LEVEL = [
    "GridMap", "MapFormatError", "make_grid", "world_to_cell", "cell_to_world",
    "inflate", "clearance_field", "load_map", "builtin_map", "builtin_maps",
    "random_map", "read_movingai_map", "read_scen", "ScenProblem", "read_text_grid",
    "rows_to_grid", "write_movingai_map", "write_npy", "read_ros_map", "plan",
    "plan_xy", "AStarOptions", "HeuristicWeight", "PlanResult", "planner_options",
    "extract_key_nodes", "segment_free", "pad_key_nodes", "RobotParams", "Weights",
    "State", "Obstacles", "ClearanceMap", "KeyNodes", "DWAConfig", "preset",
    "paper_robot", "paper_weights", "paper_config", "step", "select_control",
    "make_clearance_map", "DWAInfo", "select_controls", "simulate_missions",
    "load_scenario", "parse_scenario", "Scenario", "ScenarioError", "simulate",
    "MissionConfig", "MissionResult", "load_study", "parse_study", "Study",
    "run_study", "fit", "Episode",
]  # fmt: skip


def test_the_old_top_level_names_stay_public():
    import jaxnav

    assert set(OLD_TOP_LEVEL) <= set(jaxnav.__all__)


@pytest.mark.parametrize(
    ("old", "name"), [(m, n) for m, names in OLD_NAMES.items() for n in names]
)
def test_every_old_name_resolves_with_a_deprecation_warning(old, name):
    module = importlib.import_module(f"jaxnav.{old}")
    with pytest.deprecated_call(match=rf"jaxnav\.{old}\.{name} is deprecated.*use "):
        obj = getattr(module, name)
    assert obj is not None


def test_old_names_are_the_new_objects():
    import jaxnav
    from jaxnav.control import arcs
    from jaxnav.experiments import scenario
    from jaxnav.maps import clearance
    from jaxnav.mission import result
    from jaxnav.planning import route
    from jaxnav.presets import PAPER_WEIGHTS

    with pytest.deprecated_call():
        assert jaxnav.dwa.make_clearance_map is clearance.make_clearance_map
    with pytest.deprecated_call():
        assert jaxnav.dwa.rollout is arcs.rollout
    with pytest.deprecated_call():
        assert jaxnav.mission.simulate is result.simulate
    with pytest.deprecated_call():
        from jaxnav.scenario import PLANNERS, load_scenario
    assert load_scenario is scenario.load_scenario
    assert PLANNERS is route.PLANNER_KINDS
    with pytest.deprecated_call():
        from jaxnav.reproduce import STUDY_WEIGHTS
    assert tuple(STUDY_WEIGHTS) == (0.4, 0.1, 0.5, 0.2) == tuple(PAPER_WEIGHTS)


def test_unknown_old_names_raise_attribute_error():
    import jaxnav.dwa

    with pytest.raises(AttributeError, match="no_such_name"):
        jaxnav.dwa.no_such_name  # noqa: B018
    with pytest.raises(AttributeError, match="surrogate_losses"):
        jaxnav.batch.surrogate_losses  # noqa: B018 (removed: CHANGELOG.md)
