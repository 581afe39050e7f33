"""Model adapters: each turns a scene and a FoamNetwork into a :class:`compare.result.ModelRun`."""
