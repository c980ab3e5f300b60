"""The USD adapter: the only package that imports pxr.

Import ``usdgaze.usd.writer`` / ``usdgaze.usd.reader`` explicitly; this package's own
``__init__`` stays free of pxr so that ``usdgaze.usd.contract`` is cheap to import.
"""
