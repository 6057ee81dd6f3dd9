"""The contracts of the plugin kinds, one module each: what a plugin of that kind implements.

Plugin authors import the base classes from the package root (``from fusionstereo import
Cost, TermCost, Segmenter, ...``); these modules are where they live and are documented.
"""
