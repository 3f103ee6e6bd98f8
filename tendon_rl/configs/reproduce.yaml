# `python -m tendon_rl.reproduce experiment=NAME`: the experiment's own typed config
# (tendon_rl/experiments/configs.py), with its published defaults; `--help` lists them.
defaults:
  - experiment: stiffness_sweep
  # body=NAME (stiffness_sweep): leg (the paper's), myoelbow, motorfinger, myofinger, mjcf (body.path=FILE),
  #   feedback_leg (the kinematic-feedback study's)
  - body: leg
  - override hydra/job_logging: none
  - _self_

# reproduce writes only into `out`: no Hydra run directory, no .hydra/ copy.
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
  help:
    template: ${tendon_rl.reproduce_help:}
