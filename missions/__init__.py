"""The example missions and their terrain data, installed as ``hopmission.examples``.

``hopmission examples`` lists them and ``hopmission examples --copy DIR`` writes them (with
``data/``) to a folder; :mod:`hopmission.bundled` does the same from Python.
"""
