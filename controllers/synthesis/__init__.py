"""Offline synthesis: linear model and LFT, weights, generalized plant, H-inf, mu, D-K."""
