"""Planning a mission: the planner on a region's costs and risk, its options, summary and
baselines (:mod:`~ugvplan.plan.planner`), and one mission planned and written as a plan
folder (:mod:`~ugvplan.plan.mission`, :func:`~ugvplan.plan.mission.plan_and_write`).
"""
