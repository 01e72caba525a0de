"""Datasets in and out of other tools' formats: each module reads and writes one format, validating what it
reads before anything is written, and keeps episodes' ``source``/``interface`` tags where the format has room.

- ``lerobot``: LeRobot's v2.1 and v3.0 layouts (parquet + JSON metadata, images as videos or PNGs).
- ``robomimic``: robomimic's HDF5 file (``data/demo_i/...``, filter keys under ``mask/``).
- ``minari``: Farama Minari's datasets (what ``minari.load_dataset`` reads).
"""
