"""The navigation benchmark: scenes, episodes, metrics, runner (``hawheel bench``)."""
