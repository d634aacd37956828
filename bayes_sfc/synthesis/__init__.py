"""Synthesis: durations from rhythm, PSOLA with energy, motion warping, variants, conversion."""
