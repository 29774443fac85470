"""The held-out evaluation: each strategy of a plan driven through terrain realizations
the planner never saw (:mod:`~ugvplan.evaluation.evaluate`).
"""
