# The run of `python -m tendon_rl.train`. Fields and their documentation:
# tendon_rl/config.py (TrainConfig); algorithms: configs/algo/ and tendon_rl/algos/.
defaults:
  - train_schema
  - algo: random
  # A sweep (-m) runs its jobs in parallel, one process per core (hydra.launcher.n_jobs, default
  # -1: all cores). One option runs them elsewhere: hydra/launcher=ray (a local Ray instance, or a
  # Ray cluster with hydra.launcher.address=auto) or hydra/launcher=basic (one after another).
  - override hydra/launcher: joblib
  - _self_

# A run's directory is a function of what it computes (tendon_rl.config.run_id), the same
# whether it runs alone or in a sweep: a completed run is found there and not run again.
hydra:
  run:
    dir: ${out}/${hydra:runtime.choices.algo}/${tendon_rl.run_id:}
  sweep:
    dir: ${out}
    subdir: ${hydra:runtime.choices.algo}/${tendon_rl.run_id:}
  job:
    chdir: false
