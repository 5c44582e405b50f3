# joblib worker processes on this machine.
name: local
n_jobs: 2
batch_size: 8
