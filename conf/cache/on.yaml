# Read and write the step cache (the default).
mode: "on"
# How the files a loader or plugin reads enter the step keys: stat (path, size, mtime) or content
# (a hash of the bytes: survives copies and `touch`, costs one read of the data per process).
fingerprint: stat
