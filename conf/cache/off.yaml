# Keep results in memory only: nothing is read from or written to the cache.
mode: "off"
fingerprint: stat
