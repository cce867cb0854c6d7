"""What users touch: the command line, the pytest plugin, Rerun recordings and their reading,
the JSON Schemas of the mission file and of the summaries, and the printed tables.

The top layer: nothing below imports it.
"""
