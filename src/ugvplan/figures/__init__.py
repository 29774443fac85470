"""Figures: maps (PNG) and charts for the workflow and the report."""
