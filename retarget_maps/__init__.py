"""The retarget maps tweenkit ships: one TOML file per skeleton family (installed as ``tweenkit.retarget_maps``).

See :mod:`tweenkit.retarget.maps` for what a map says; ``$TWEENKIT_MAPS`` adds folders of your own.
"""
