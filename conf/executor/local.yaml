# In-process thread pool: no server, the default.
name: local
workers: 2
