"""Metrics over episodes and seeds, and the plots of the paper's figures."""
