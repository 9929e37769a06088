"""The downstream task (paper §4.4, App. A): explore, then localise goal images and navigate to goals.

Modules: queries (the query set), exploration (the cached exploration phase), house_jobs (per-house
jobs and their runner), localize and navigate (the two tasks: plan, run, summarise).

Protocol:
- Exploration phase: per test house, the exploration agent runs
  DOWNSTREAM_EXPLORE_STEPS (1500) noise-free steps from a seeded start; the
  experience set is its trajectory (true poses, with the RGB view at each)
  and the env's true-pose occupancy map. One exploration per (agent, house) is
  cached and reused by both tasks.
- Queries: per house, 50 seeded goal poses (position uniform over the
  reachable region, yaw uniform) and, for navigation, a start pose drawn the
  same way with a true geodesic distance of at least MIN_GEODESIC_M. The set
  is written to a JSON file for the houses asked (like the coverage episode set,
  every house pinned by its SHA-256), grows when more are asked, and is the same
  for every agent. Each house result records its queries' digest and where they
  come from (queries_source), which a study checks without building the set.
- Localisation: localize (features, matching, scoring). Navigation/SPL: navigate (the metric,
  the episode loop of explorenav.navigation.GoalNavigator, with the exploration map and with no prior map).

Results layout (JSON and CSV, written atomically; a re-run skips houses whose
file exists with the same queries, so a killed run resumes):

  RESULTS/downstream_explore/AGENT/HOUSE.npz   the cached exploration (with --out OUT: OUT/explore/HOUSE.npz)
  RESULTS/localization/AGENT/FEATURES/HOUSE.json   per query: top-5 matches, errors
  RESULTS/localization/AGENT/summary.json      per feature set: top-1/top-5 curves 0-5 m
  RESULTS/localization/AGENT/curve.csv         features, threshold_m, top1, top5
  RESULTS/spl/AGENT/HOUSE.json                 per query: path, steps, arrivals (with exploration)
  RESULTS/spl/no-exploration/HOUSE.json        the same with no prior map (agent-independent, shared;
                                               with --out OUT: OUT/../no-exploration)
  RESULTS/spl/AGENT/summary.json, table.csv    SPL, success, path ratio per radius, both conditions

explorenav.figures.downstream draws the localisation curves and the SPL table
from those summaries.
"""

from explorenav.tasks.downstream.exploration import Exploration, explore, explore_cache_dir, explore_key, load_exploration
from explorenav.tasks.downstream.house_jobs import NO_EXPLORATION, DownstreamSetup, HouseJob, job_done, no_exploration_folder, result_folder, run_house_jobs
from explorenav.tasks.downstream.localize import plan_localization, run_localization, summarise_localization
from explorenav.tasks.downstream.navigate import plan_spl, run_spl, summarise_spl
from explorenav.tasks.downstream.queries import DEFAULT_QUERIES_FILE, ensure_query_set, load_query_set, make_query_set, queries_digest, select_queries

__all__ = ["DEFAULT_QUERIES_FILE", "DownstreamSetup", "Exploration", "HouseJob", "NO_EXPLORATION", "no_exploration_folder", "ensure_query_set", "explore", "explore_cache_dir", "explore_key",
           "job_done", "load_exploration", "load_query_set", "make_query_set", "plan_localization", "plan_spl", "queries_digest", "result_folder", "run_house_jobs",
           "run_localization", "run_spl", "select_queries", "summarise_localization", "summarise_spl"]  # fmt: skip
