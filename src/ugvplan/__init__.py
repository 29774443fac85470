"""ugvplan: risk-averse off-road route planning under map uncertainty."""

__version__ = "0.1.0"
