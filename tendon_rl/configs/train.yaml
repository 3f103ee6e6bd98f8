# The run of `python -m tendon_rl.train`. Fields, their documentation and rules:
# tendon_rl/config.py (TrainConfig) and tendon_rl/algos/configs.py; `--help` lists them.
defaults:
  - train_schema
  - algo: random
  # body=NAME: leg (the paper's), myoelbow, motorfinger, myofinger, mjcf (body.path=FILE),
  #   feedback_leg (the kinematic-feedback study's)
  - body: leg
  # A sweep (-m) runs its jobs in parallel, one process per core (hydra.launcher.n_jobs, default
  # -1: all cores). One option runs them elsewhere: hydra/launcher=ray (a local Ray instance, or a
  # Ray cluster with hydra.launcher.address=auto) or hydra/launcher=basic (one after another).
  - override hydra/launcher: joblib
  # tendon_rl logs nothing through Python's logging: no train.log in each run directory.
  - override hydra/job_logging: none
  - _self_

# A run's directory is a function of what it computes (tendon_rl.train.run_id), the same
# whether it runs alone or in a sweep: a completed run is found there and not run again.
# Its config.yaml is the resolved config; Hydra's own copy (.hydra/) is not written.
hydra:
  run:
    dir: ${out}/${hydra:runtime.choices.algo}/${tendon_rl.run_id:}
  sweep:
    dir: ${out}
    subdir: ${hydra:runtime.choices.algo}/${tendon_rl.run_id:}
  output_subdir: null
  job:
    chdir: false
  help:
    template: ${tendon_rl.train_help:}
