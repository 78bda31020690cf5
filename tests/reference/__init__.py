"""Slow, obvious NumPy twins of every numba kernel, for the tests to compare against."""
