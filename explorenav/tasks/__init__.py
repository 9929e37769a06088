"""Evaluation tasks: single rollouts, coverage, noise, affordance, downstream navigation."""
