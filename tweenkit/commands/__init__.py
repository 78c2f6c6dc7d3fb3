"""The commands of the ``tweenkit`` command line, one module per group (files, model, web), with the options they share."""
