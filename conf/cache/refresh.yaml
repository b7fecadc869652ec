# Recompute every step and overwrite its cache entry.
mode: refresh
fingerprint: stat
