# The run of `python -m tendon_rl.train`. Fields and their documentation:
# tendon_rl/config.py (TrainConfig); algorithms: configs/algo/ and tendon_rl/algos/.
defaults:
  - train_schema
  - algo: random
  - _self_

hydra:
  run:
    dir: runs/${hydra:runtime.choices.algo}/${now:%Y-%m-%d_%H-%M-%S}_k${stiffness}_s${seed}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra:job.num}_${hydra:job.override_dirname}
  job:
    chdir: false
