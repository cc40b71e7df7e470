# no callbacks at all (callbacks=none)
