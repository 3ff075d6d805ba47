"""Obstacle-avoidance study of an obstacle task (the differential-drive robot: paper Sec. VI, Fig. 9).

By concern: :mod:`.scenarios` (seeded and user paths with static obstacles), :mod:`.simulation`
(the robot's plant, on any of its task's models, inside a world holding every obstacle),
:mod:`.metrics` (safety and tracking per run, totals) and :mod:`.report` (plots, Markdown);
:mod:`.study` runs them: ``run_obstacle_study`` is the entry point. Everything about the robot
(its disc, the safety margin, the scenario speed, how an obstacle enters its policy state) is
read from the task (``Task.obstacles``), never from a particular plant module.
"""
from transmpc_mjx.evaluation.obstacles.metrics import (AWAY_MARGIN, LAG_TOLERANCE, RETURN_TOLERANCE, clearances,
                                                       obstacle_metrics, summarise)
from transmpc_mjx.evaluation.obstacles.report import COLUMNS, obstacle_markdown, plot_scenario
from transmpc_mjx.evaluation.obstacles.scenarios import (DEFAULT_PLANT, MAX_OFFSET, N_STEPS, Scenario, check_obstacles,
                                                         curvature_path, load_obstacles, load_scenario, make_scenarios,
                                                         obstacle_task)
from transmpc_mjx.evaluation.obstacles.simulation import (on_host, run_controller, same_task, scenario_plant,
                                                          world_plant, world_state)
from transmpc_mjx.evaluation.obstacles.study import run_obstacle_study, study_plant

__all__ = ["AWAY_MARGIN", "COLUMNS", "DEFAULT_PLANT", "LAG_TOLERANCE", "MAX_OFFSET", "N_STEPS", "RETURN_TOLERANCE",
           "Scenario", "check_obstacles", "clearances", "curvature_path", "load_obstacles", "load_scenario",
           "make_scenarios", "obstacle_markdown", "obstacle_metrics", "obstacle_task", "on_host", "plot_scenario",
           "run_controller", "run_obstacle_study", "same_task", "scenario_plant", "study_plant", "summarise",
           "world_plant", "world_state"]
