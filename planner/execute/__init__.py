"""Execution: a mission flown hop after hop (decide → fly → land → settle → next), dispersion
campaigns of it, a plan's check by MuJoCo, and the result objects and summaries they produce.
"""
