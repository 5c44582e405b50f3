# A dask.distributed cluster: the scheduler at `address`, or a LocalCluster of
# n_workers processes on 127.0.0.1 when address is null. `timeout` (s) bounds connecting.
# Batches are larger than local ones: each task costs the scheduler a few ms.
name: dask
address: null
n_workers: 2
batch_size: 32
timeout: 10
