"""Whole-dataset work above the pipeline's layers: the benchmark, training, dataset export.

``datasets`` opens folders/zips of clips with their split; ``lafan1_cache`` retargets a split
onto LaFAN1 (cached); ``protocol`` holds the LaFAN1 benchmark's windows and constants, shared
by ``benchmark`` and ``train``; ``lafan1_layout`` writes a dataset in LaFAN1's own file layout.
"""
