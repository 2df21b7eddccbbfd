"""Benchmarks (``make bench``): accuracy against the Cramér-Rao bound, speed against sdypy-EMA,
the whole pipeline's time, and the scaling of a synthetic campaign.

Not a reduction stage: like the tests, the benchmarks know the truth of what they generate (the
campaign generator uses the virtual laboratory). No stage imports this package.
"""
