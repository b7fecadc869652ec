# Each step becomes a Prefect task inside a Prefect flow run. Without PREFECT_API_URL Prefect starts
# a temporary local server in this process (5-15 s); point PREFECT_API_URL at a long-running
# `prefect server start` to share one server (and its UI) between runs and multirun jobs.
name: prefect
task_runner: thread   # thread | dask
workers: 4
retries: 0
retry_delay_s: 0
dask_address: null    # scheduler address for task_runner=dask; null starts a local cluster
